"""wheatnav.sim."""
