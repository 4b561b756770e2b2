"""Command-line interface: ``wheatnav <command> ...``."""
