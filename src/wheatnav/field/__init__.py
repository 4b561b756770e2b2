"""wheatnav.field."""
