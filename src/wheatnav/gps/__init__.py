"""wheatnav.gps."""
