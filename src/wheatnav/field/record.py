"""Boundary recording from a stream of fixes.

Three ways to mark the field:

* **corners, interactive**: stand at a corner and press Enter; the fixes of the last
  ``average_s`` seconds (or, when the mark comes first, the next ones) are averaged.
* **corners from stops**: stop at each corner for ``stop_s`` seconds; each stationary
  period (fixes within ``stop_radius_m`` of their mean) becomes a corner.
* **along the edge**: drive/walk the edge; a point is kept every ``every_m`` metres.

Then `BoundaryRecorder.boundary()` fits the rectangle (paper's rectangular field) or,
with ``shape="polygon"``, keeps the marked polygon.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from wheatnav.field.boundary import Boundary, BoundaryError, Rectangle, fit_rectangle
from wheatnav.field.enu import Origin, geodetic_to_enu


@dataclass
class Corner:
    """An averaged corner: ENU metres, fix count, 1-sigma spread (m)."""

    x_m: float
    y_m: float
    n_fixes: int
    spread_m: float


@dataclass
class BoundaryRecorder:
    """Collects fixes and marks; see the module docstring.

    Parameters
    ----------
    average_s : float
        Corner averaging window, seconds of fixes before (or after) a mark.
    stop_s, stop_radius_m : float
        Corners-from-stops: minimum stationary time (s) and radius (m).
    every_m : float
        Edge mode: keep a point every this many metres.
    """

    average_s: float = 5.0
    stop_s: float = 8.0
    stop_radius_m: float = 1.5
    every_m: float = 2.0
    origin: Origin | None = None
    _fixes: list = field(default_factory=list)  # (t_s, x, y)
    corners: list = field(default_factory=list)
    _pending_marks: list = field(default_factory=list)
    edge_points: list = field(default_factory=list)

    def add_fix(self, fix, t_s: float | None = None) -> None:
        """Add a `Fix` (NoFix states are ignored). ``t_s``: receive time, seconds."""
        if not getattr(fix, "has_fix", False):
            return
        if t_s is None:
            t_s = fix.received_s if fix.received_s is not None else (
                fix.time.timestamp() if fix.time is not None else float(len(self._fixes)))
        if self.origin is None:
            self.origin = Origin(fix.lat_deg, fix.lon_deg, fix.alt_m or 0.0)
        e, n, _ = geodetic_to_enu(fix.lat_deg, fix.lon_deg, None, self.origin)
        self._fixes.append((float(t_s), float(e), float(n)))
        if not self.edge_points or math.hypot(e - self.edge_points[-1][0],
                                              n - self.edge_points[-1][1]) >= self.every_m:
            self.edge_points.append((float(e), float(n)))
        self._resolve_pending()

    def mark_corner(self, t_s: float) -> Corner | None:
        """Mark a corner at time ``t_s``: average the fixes of the last ``average_s``.

        Returns the corner, or None when no fix is in the window yet (then the next
        ``average_s`` seconds of fixes are used as they arrive).
        """
        window = [(x, y) for t, x, y in self._fixes if t_s - self.average_s <= t <= t_s + 0.5]
        if not window:
            self._pending_marks.append(t_s)
            return None
        return self._add_corner(window)

    def _resolve_pending(self) -> None:
        if not self._pending_marks:
            return
        t_mark = self._pending_marks[0]
        if self._fixes[-1][0] >= t_mark + self.average_s:
            window = [(x, y) for t, x, y in self._fixes if t_mark <= t <= t_mark + self.average_s]
            self._pending_marks.pop(0)
            if window:
                self._add_corner(window)

    def _add_corner(self, window) -> Corner:
        a = np.asarray(window)
        m = a.mean(axis=0)
        spread = float(np.sqrt(np.mean(np.sum((a - m) ** 2, axis=1)))) if len(a) > 1 else 0.0
        c = Corner(float(m[0]), float(m[1]), len(a), spread)
        self.corners.append(c)
        return c

    def corners_from_stops(self) -> list[Corner]:
        """Stationary periods of >= ``stop_s`` within ``stop_radius_m`` -> corners."""
        out: list[Corner] = []
        f = self._fixes
        i = 0
        while i < len(f):
            j = i
            while j + 1 < len(f):
                seg = np.asarray([(x, y) for _, x, y in f[i : j + 2]])
                if np.max(np.hypot(*(seg - seg.mean(axis=0)).T)) > self.stop_radius_m:
                    break
                j += 1
            if f[j][0] - f[i][0] >= self.stop_s:
                seg = np.asarray([(x, y) for _, x, y in f[i : j + 1]])
                # The first and last fixes of a stop are still arriving / already leaving:
                # drop a fifth at each end so the walk does not pull the corner inwards.
                k = len(seg) // 5
                if k:
                    seg = seg[k:-k]
                m = seg.mean(axis=0)
                spread = float(np.sqrt(np.mean(np.sum((seg - m) ** 2, axis=1))))
                out.append(Corner(float(m[0]), float(m[1]), len(seg), spread))
                i = j + 1
            else:
                i += 1
        # Standing still at the start and again at the end on the first corner: merge.
        if len(out) > 1 and math.hypot(out[0].x_m - out[-1].x_m, out[0].y_m - out[-1].y_m) < 2 * self.stop_radius_m:
            out.pop()
        self.corners = out
        return out

    def boundary(self, mode: str = "corners", shape: str = "rectangle") -> Boundary:
        """Build the boundary.

        Parameters
        ----------
        mode : {"corners", "edge"}
            Use the marked/stopped corners, or the points recorded along the edge.
        shape : {"rectangle", "polygon"}
            Fit the paper's rectangle, or keep the polygon as marked.
        """
        if self.origin is None:
            raise BoundaryError("no GPS fix received: nothing to record")
        if mode == "corners":
            pts = np.asarray([(c.x_m, c.y_m) for c in self.corners])
            need = 4 if shape == "rectangle" else 3
            if len(pts) < need:
                raise BoundaryError(f"{len(pts)} corners marked, need at least {need}")
        elif mode == "edge":
            pts = np.asarray(self.edge_points)
            if len(pts) < 4:
                raise BoundaryError(f"only {len(pts)} edge points recorded, need at least 4 "
                                    f"(move more than {self.every_m} m between points)")
        else:
            raise ValueError(f"mode {mode!r} is not 'corners' or 'edge'")
        props = {"recorded_with": mode, "points": int(len(pts)),
                 "fixes": int(len(self._fixes))}
        if shape == "rectangle":
            rect = fit_rectangle(pts, ordered_corners=(mode == "corners" and len(pts) == 4))
            return _rect_boundary(rect, self.origin, props)
        if shape != "polygon":
            raise ValueError(f"shape {shape!r} is not 'rectangle' or 'polygon'")
        from shapely.geometry import Polygon

        poly = Polygon(pts) if mode == "corners" else Polygon(pts).convex_hull
        return Boundary(self.origin, poly, None, props)


def _rect_boundary(rect: Rectangle, origin: Origin, props: dict) -> Boundary:
    from shapely.geometry import Polygon

    return Boundary(origin, Polygon(rect.corners()), rect, props)
