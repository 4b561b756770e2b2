"""Field boundaries: rectangle fits, GeoJSON load/save (atomic), validation.

A boundary is a polygon in WGS84, stored as a GeoJSON Feature (``[lon, lat]`` order,
RFC 7946) whose properties hold the local ENU origin and, for the paper's rectangular
field, the fitted rectangle (length, width, heading). In memory it is also kept in the
local ENU frame (metres) for geometry.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import shapely
from shapely.geometry import Polygon
from shapely.validation import explain_validity

from wheatnav.atomic import write_text_atomic
from wheatnav.field.enu import Origin, enu_to_geodetic, geodetic_to_enu


class BoundaryError(ValueError):
    """A boundary file or polygon that cannot be used (one-line message)."""


@dataclass(frozen=True)
class Rectangle:
    """A rectangle in local ENU metres.

    Attributes
    ----------
    center_xy : tuple of float
    length_m : float
        Longer side, metres.
    width_m : float
        Shorter side, metres.
    angle_rad : float
        Direction of the long side, CCW from east, in [0, pi).
    rms_m : float
        RMS distance of the fitted points from the rectangle outline, metres.
    """

    center_xy: tuple[float, float]
    length_m: float
    width_m: float
    angle_rad: float
    rms_m: float = 0.0

    def corners(self) -> np.ndarray:
        """(4, 2) float corners, counter-clockwise."""
        c, s = math.cos(self.angle_rad), math.sin(self.angle_rad)
        u = np.array([c, s]) * self.length_m / 2
        v = np.array([-s, c]) * self.width_m / 2
        o = np.array(self.center_xy)
        return np.array([o - u - v, o + u - v, o + u + v, o - u + v])


def fit_rectangle(points_xy, ordered_corners: bool | None = None) -> Rectangle:
    """Least-squares rectangle through points on its outline.

    Parameters
    ----------
    points_xy : array_like, shape (N, 2)
        ENU metres. Either the 4 marked corners (in walking order) or any number of points
        recorded along the edges.
    ordered_corners : bool or None
        Treat the points as corners in order (default: True when N == 4).

    The orientation is searched over [0, 90) degrees (coarse grid, then golden-section
    refinement) minimising the squared distance of each point to the nearest side of the
    minimum-area rectangle of that orientation; with 4 ordered corners the direction is
    the mean of the 4 side directions folded modulo 90 degrees, which is the
    least-squares answer for noisy corners.
    """
    pts = np.asarray(points_xy, dtype=float)
    if pts.ndim != 2 or pts.shape[1] != 2 or len(pts) < 3:
        raise BoundaryError(f"need at least 3 points (N, 2) to fit a rectangle, got shape {pts.shape}")
    if not np.all(np.isfinite(pts)):
        raise BoundaryError("rectangle points hold NaN or infinite values")
    if ordered_corners is None:
        ordered_corners = len(pts) == 4
    if ordered_corners:
        # Walking order is expected; sorting by angle about the centroid also accepts
        # corners marked in any order (a rectangle's corners are convex).
        c = pts.mean(axis=0)
        pts = pts[np.argsort(np.arctan2(pts[:, 1] - c[1], pts[:, 0] - c[0]))]
        sides = np.roll(pts, -1, axis=0) - pts
        ang = np.arctan2(sides[:, 1], sides[:, 0])
        # Fold to modulo 90 degrees, average on the circle (x4 trick).
        theta = math.atan2(np.sin(4 * ang).sum(), np.cos(4 * ang).sum()) / 4.0
        rect = _rect_at(pts, theta, corners=True)
    else:
        grid = np.radians(np.arange(0.0, 90.0, 1.0))
        costs = [_outline_cost(pts, t) for t in grid]
        t0 = float(grid[int(np.argmin(costs))])
        lo, hi = t0 - math.radians(1), t0 + math.radians(1)
        g = (math.sqrt(5) - 1) / 2
        for _ in range(40):
            a, b = hi - g * (hi - lo), lo + g * (hi - lo)
            if _outline_cost(pts, a) < _outline_cost(pts, b):
                hi = b
            else:
                lo = a
        rect = _rect_at(pts, 0.5 * (lo + hi), corners=False)
    return rect


def _rect_at(pts: np.ndarray, theta: float, corners: bool) -> Rectangle:
    c, s = math.cos(theta), math.sin(theta)
    u = pts @ np.array([c, s])
    v = pts @ np.array([-s, c])
    if corners:
        # Corners sit half on each extreme: the LS side positions are the means of the two
        # lowest / two highest projections.
        us, vs = np.sort(u), np.sort(v)
        k = len(pts) // 2
        u0, u1 = us[:k].mean(), us[-k:].mean()
        v0, v1 = vs[:k].mean(), vs[-k:].mean()
    else:
        u0, u1, v0, v1 = _ls_sides(u, v)
    cu, cv = (u0 + u1) / 2, (v0 + v1) / 2
    center = (cu * c - cv * s, cu * s + cv * c)
    lu, lv = u1 - u0, v1 - v0
    d = np.minimum.reduce([np.abs(u - u0), np.abs(u - u1), np.abs(v - v0), np.abs(v - v1)])
    rms = float(np.sqrt(np.mean(d**2)))
    if lu >= lv:
        return Rectangle(center, float(lu), float(lv), theta % math.pi, rms)
    return Rectangle(center, float(lv), float(lu), (theta + math.pi / 2) % math.pi, rms)


def _ls_sides(u, v):
    """Assign each point to its nearest side of the bounding box, then re-fit each side as
    the mean of its points (a few iterations of alternating least squares)."""
    u0, u1, v0, v1 = u.min(), u.max(), v.min(), v.max()
    for _ in range(5):
        d = np.stack([np.abs(u - u0), np.abs(u - u1), np.abs(v - v0), np.abs(v - v1)])
        side = np.argmin(d, axis=0)
        for k, (arr, cur) in enumerate(((u, u0), (u, u1), (v, v0), (v, v1))):
            sel = side == k
            if np.any(sel):
                val = float(arr[sel].mean())
                if k == 0:
                    u0 = val
                elif k == 1:
                    u1 = val
                elif k == 2:
                    v0 = val
                else:
                    v1 = val
            del cur
    return u0, u1, v0, v1


def _outline_cost(pts: np.ndarray, theta: float) -> float:
    c, s = math.cos(theta), math.sin(theta)
    u = pts @ np.array([c, s])
    v = pts @ np.array([-s, c])
    u0, u1, v0, v1 = _ls_sides(u, v)
    d = np.minimum.reduce([np.abs(u - u0), np.abs(u - u1), np.abs(v - v0), np.abs(v - v1)])
    return float(np.sum(d**2))


def min_area_rectangle(points_xy) -> Rectangle:
    """Minimum-area enclosing rectangle (rotating calipers via shapely)."""
    pts = np.asarray(points_xy, dtype=float)
    rect = shapely.minimum_rotated_rectangle(shapely.MultiPoint(pts))
    if rect.geom_type != "Polygon":
        raise BoundaryError("points are collinear: no rectangle")
    xy = np.asarray(rect.exterior.coords)[:4]
    sides = np.roll(xy, -1, axis=0) - xy
    theta = math.atan2(sides[0, 1], sides[0, 0])
    return _rect_at(xy, theta, corners=True)


@dataclass(frozen=True)
class Boundary:
    """A field boundary.

    Attributes
    ----------
    origin : Origin
        ENU origin (normally the first corner).
    polygon : shapely Polygon
        Boundary in ENU metres, counter-clockwise.
    rectangle : Rectangle or None
        Fitted rectangle when the field was recorded as one.
    properties : dict
        Extra metadata saved with it (recording method, fix counts...).
    """

    origin: Origin
    polygon: Polygon
    rectangle: Rectangle | None = None
    properties: dict = field(default_factory=dict)

    def __post_init__(self):
        validate_polygon(self.polygon, "boundary")

    @property
    def area_m2(self) -> float:
        return float(self.polygon.area)

    def side_lengths_m(self) -> list[float]:
        xy = np.asarray(self.polygon.exterior.coords)
        return [float(v) for v in np.hypot(*np.diff(xy, axis=0).T)]

    def vertices_geodetic(self) -> np.ndarray:
        """(N, 2) ``[lon, lat]`` degrees of the outline (closed ring)."""
        xy = np.asarray(self.polygon.exterior.coords)
        lat, lon, _ = enu_to_geodetic(xy[:, 0], xy[:, 1], np.zeros(len(xy)), self.origin)
        return np.column_stack([lon, lat])

    @classmethod
    def from_geodetic(cls, lonlat, origin: Origin | None = None, rectangle: Rectangle | None = None,
                      properties: dict | None = None) -> Boundary:
        ll = np.asarray(lonlat, dtype=float)
        if ll.ndim != 2 or ll.shape[1] < 2 or len(ll) < 3:
            raise BoundaryError(f"boundary needs >= 3 [lon, lat] vertices, got shape {ll.shape}")
        if origin is None:
            origin = Origin(float(ll[0, 1]), float(ll[0, 0]))
        e, n, _ = geodetic_to_enu(ll[:, 1], ll[:, 0], None, origin)
        poly = Polygon(np.column_stack([e, n]))
        return cls(origin, shapely.geometry.polygon.orient(poly, 1.0) if poly.is_valid else poly,
                   rectangle, dict(properties or {}))

    def to_geojson(self) -> dict:
        props = dict(self.properties)
        props["origin"] = {"lat": self.origin.lat_deg, "lon": self.origin.lon_deg, "alt_m": self.origin.alt_m}
        props["area_m2"] = round(self.area_m2, 3)
        if self.rectangle is not None:
            r = self.rectangle
            props["rectangle"] = {"center_enu_m": [r.center_xy[0], r.center_xy[1]], "length_m": r.length_m,
                                  "width_m": r.width_m, "angle_deg": math.degrees(r.angle_rad),
                                  "rms_m": r.rms_m}
        ring = [[round(float(lon), 9), round(float(lat), 9)] for lon, lat in self.vertices_geodetic()]
        return {"type": "Feature", "properties": props,
                "geometry": {"type": "Polygon", "coordinates": [ring]}}

    def save(self, path: str | Path) -> Path:
        """Write as GeoJSON atomically (no half-written file on a crash)."""
        return write_text_atomic(path, json.dumps(self.to_geojson(), indent=1) + "\n")


def validate_polygon(poly: Polygon, what: str = "boundary") -> None:
    """Raise BoundaryError (one line) for empty, degenerate or self-intersecting polygons."""
    if poly.is_empty or poly.geom_type != "Polygon":
        raise BoundaryError(f"{what} is empty or not a polygon")
    if not poly.is_valid:
        reason = explain_validity(poly)
        if "Self-intersection" in reason or "Ring Self-intersection" in reason:
            raise BoundaryError(f"{what} crosses itself ({reason.lower()}); record the corners in walking order")
        raise BoundaryError(f"{what} is not a valid polygon ({reason})")
    if poly.area < 1.0:
        raise BoundaryError(f"{what} encloses {poly.area:.2f} m2: too small for a field")


def load_boundary(path: str | Path) -> Boundary:
    """Read a boundary GeoJSON (Feature, FeatureCollection with one polygon, or a bare Polygon).

    Raises
    ------
    BoundaryError
        One line naming the file and what is wrong with it.
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise BoundaryError(f"{path}: no such file") from None
    except UnicodeDecodeError:
        raise BoundaryError(f"{path}: not a text (UTF-8) GeoJSON file") from None
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as exc:
        raise BoundaryError(f"{path}: not valid JSON (line {exc.lineno} column {exc.colno}: {exc.msg})") from None
    try:
        geom, props = _find_polygon(doc)
        ring = geom["coordinates"][0]
        ll = np.asarray(ring, dtype=float)
        if ll.ndim != 2 or ll.shape[1] < 2:
            raise BoundaryError("polygon ring is not a list of [lon, lat] pairs")
        if np.any(~np.isfinite(ll)) or np.any(np.abs(ll[:, 0]) > 180) or np.any(np.abs(ll[:, 1]) > 90):
            raise BoundaryError("polygon coordinates are not [lon, lat] degrees")
        origin = None
        o = props.get("origin") if isinstance(props, dict) else None
        if isinstance(o, dict) and "lat" in o and "lon" in o:
            origin = Origin(float(o["lat"]), float(o["lon"]), float(o.get("alt_m", 0.0)))
        rect = None
        r = props.get("rectangle") if isinstance(props, dict) else None
        if isinstance(r, dict):
            rect = Rectangle(tuple(float(v) for v in r["center_enu_m"]), float(r["length_m"]),
                             float(r["width_m"]), math.radians(float(r["angle_deg"])), float(r.get("rms_m", 0)))
        extra = {k: v for k, v in props.items() if k not in ("origin", "rectangle", "area_m2")}
        return Boundary.from_geodetic(ll[:, :2], origin, rect, extra)
    except BoundaryError as exc:
        raise BoundaryError(f"{path}: {exc}") from None
    except (KeyError, IndexError, TypeError, ValueError) as exc:
        raise BoundaryError(f"{path}: not a GeoJSON polygon boundary ({type(exc).__name__}: {exc})") from None


def _find_polygon(doc) -> tuple[dict, dict]:
    if not isinstance(doc, dict):
        raise BoundaryError("GeoJSON top level is not an object")
    kind = doc.get("type")
    if kind == "FeatureCollection":
        feats = [f for f in doc.get("features", []) if isinstance(f, dict)
                 and isinstance(f.get("geometry"), dict) and f["geometry"].get("type") == "Polygon"]
        if len(feats) != 1:
            raise BoundaryError(f"FeatureCollection holds {len(feats)} polygons, expected exactly 1")
        doc = feats[0]
        kind = "Feature"
    if kind == "Feature":
        geom = doc.get("geometry")
        if not isinstance(geom, dict) or geom.get("type") != "Polygon":
            raise BoundaryError("Feature geometry is not a Polygon")
        props = doc.get("properties") or {}
        return geom, props if isinstance(props, dict) else {}
    if kind == "Polygon":
        return doc, {}
    raise BoundaryError(f"GeoJSON type {kind!r} is not a Feature/FeatureCollection/Polygon")
