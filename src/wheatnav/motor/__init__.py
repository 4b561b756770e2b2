"""wheatnav.motor."""
