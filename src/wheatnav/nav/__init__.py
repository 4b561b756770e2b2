"""wheatnav.nav."""
