"""Geofence: is the vehicle inside the field, and how far is the boundary?"""

from __future__ import annotations

import enum
from dataclasses import dataclass

import numpy as np
import shapely
from shapely.geometry import Polygon

from wheatnav.field.boundary import Boundary, validate_polygon
from wheatnav.field.enu import geodetic_to_enu


class FenceState(enum.Enum):
    """Where a position is relative to the fence."""

    INSIDE = "inside"  # inside, farther than the margin from the boundary
    NEAR_EDGE = "near_edge"  # inside, within the margin: slow down / turn
    OUTSIDE = "outside"  # outside the boundary: stop
    UNKNOWN = "unknown"  # no position (no fix): the navigator decides


@dataclass(frozen=True)
class FenceReport:
    """Result of a fence check: state and signed distance (m, + inside) to the boundary."""

    state: FenceState
    distance_m: float | None


class Geofence:
    """Point-in-polygon and signed distance to a boundary, in local ENU metres.

    Parameters
    ----------
    boundary : Boundary or shapely Polygon (ENU metres)
    margin_m : float
        Inside but closer than this to the boundary -> NEAR_EDGE.
    """

    def __init__(self, boundary: Boundary | Polygon, margin_m: float = 1.0):
        if not margin_m >= 0:
            raise ValueError(f"margin_m {margin_m!r} must be >= 0")
        self.boundary = boundary if isinstance(boundary, Boundary) else None
        poly = boundary.polygon if isinstance(boundary, Boundary) else boundary
        validate_polygon(poly)
        self.polygon = poly
        self._ring = poly.exterior
        shapely.prepare(self.polygon)
        self.margin_m = float(margin_m)

    @classmethod
    def from_file(cls, path, margin_m: float = 1.0) -> Geofence:
        """Fence from a boundary GeoJSON (`load_boundary`; BoundaryError on a bad file)."""
        from wheatnav.field.boundary import load_boundary

        return cls(load_boundary(path), margin_m)

    def signed_distance(self, x_m, y_m):
        """Distance (m) to the boundary, positive inside, negative outside. Vectorised."""
        x = np.asarray(x_m, dtype=float)
        y = np.asarray(y_m, dtype=float)
        pts = shapely.points(x, y)
        d = shapely.distance(self._ring, pts)
        for hole in self.polygon.interiors:
            d = np.minimum(d, shapely.distance(hole, pts))
        inside = shapely.contains_xy(self.polygon, x, y)
        out = np.where(inside, d, -d)
        return float(out) if out.ndim == 0 else out

    def contains(self, x_m, y_m):
        """True where the point is inside the boundary (vectorised)."""
        r = shapely.contains_xy(self.polygon, np.asarray(x_m, float), np.asarray(y_m, float))
        return bool(r) if np.ndim(r) == 0 else r

    def check(self, x_m: float | None, y_m: float | None) -> FenceReport:
        """State for one position; None (no fix) -> UNKNOWN, never an exception."""
        if x_m is None or y_m is None or not (np.isfinite(x_m) and np.isfinite(y_m)):
            return FenceReport(FenceState.UNKNOWN, None)
        d = self.signed_distance(x_m, y_m)
        if d < 0:
            return FenceReport(FenceState.OUTSIDE, d)
        if d < self.margin_m:
            return FenceReport(FenceState.NEAR_EDGE, d)
        return FenceReport(FenceState.INSIDE, d)

    def check_fix(self, fix) -> FenceReport:
        """State for a `Fix`/`NoFix` (needs a Boundary with an origin)."""
        if fix is None or not getattr(fix, "has_fix", False) or self.boundary is None:
            return FenceReport(FenceState.UNKNOWN, None)
        e, n, _ = geodetic_to_enu(fix.lat_deg, fix.lon_deg, None, self.boundary.origin)
        return self.check(e, n)
