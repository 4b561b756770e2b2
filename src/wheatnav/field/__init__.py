"""wheatnav.field: local ENU coordinates, field boundaries (record, GeoJSON), geofence, tracks."""

from wheatnav.field.boundary import (
    Boundary,
    BoundaryError,
    Rectangle,
    fit_rectangle,
    load_boundary,
    min_area_rectangle,
)
from wheatnav.field.enu import Origin, enu_to_geodetic, geodetic_to_enu
from wheatnav.field.geofence import FenceReport, FenceState, Geofence

__all__ = [
    "Boundary", "BoundaryError", "FenceReport", "FenceState", "Geofence", "Origin", "Rectangle",
    "enu_to_geodetic", "fit_rectangle", "geodetic_to_enu", "load_boundary", "min_area_rectangle",
]
