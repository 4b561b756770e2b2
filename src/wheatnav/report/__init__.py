"""wheatnav.report."""
