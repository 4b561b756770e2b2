"""wheatnav: low-cost vision-based navigation for small wheat-harvesting robots."""

__version__ = "0.1.0"
