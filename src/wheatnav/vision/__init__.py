"""wheatnav.vision."""
