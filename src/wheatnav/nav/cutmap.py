"""What the navigator has cut so far, in its own odometry frame.

The cutter bar's sweeps (from the odometry pose and the commanded cutter state) are drawn
into a raster over field + gap. The map is the navigator's memory of the cut/uncut boundary:
it predicts where the crop in front of the bar ends (the end line of the run is the inner
edge of the strip cut a lap earlier) and where the cut/uncut edge beside the bar should be.
Vision measures both; the map is the prior it is checked against, so that a frame whose
crop mask is wrong (lying straw, the gap's weeds or the vehicle's shadow taken for crop)
cannot move the end of a run or the edge by metres. The map is only as good as odometry:
the navigator weighs it by how well it has agreed with vision so far.
"""

from __future__ import annotations

import math

import cv2
import numpy as np

from wheatnav.camera.model import Pose2D


class CutMap:
    """Raster of cut ground in the odometry frame.

    Parameters
    ----------
    field_xy : (x0, y0, x1, y1)
        The crop rectangle, metres (odometry frame = field frame at the start).
    margin_m : float
        Extra raster around the field (the gap), metres.
    cell_m : float
        Raster cell size, metres.
    """

    def __init__(self, field_xy: tuple[float, float, float, float], margin_m: float = 3.0,
                 cell_m: float = 0.025) -> None:
        x0, y0, x1, y1 = (float(v) for v in field_xy)
        if not (x1 > x0 and y1 > y0):
            raise ValueError(f"field_xy={field_xy!r}: must be (x0, y0, x1, y1) with x1 > x0, y1 > y0")
        if not (0.005 <= cell_m <= 0.5):
            raise ValueError(f"cell_m={cell_m!r}: must be in [0.005, 0.5] m")
        self.field = (x0, y0, x1, y1)
        self.cell_m = float(cell_m)
        self.ox, self.oy = x0 - margin_m, y0 - margin_m
        self.cols = int(math.ceil((x1 - x0 + 2 * margin_m) / cell_m))
        self.rows = int(math.ceil((y1 - y0 + 2 * margin_m) / cell_m))
        self.cut = np.zeros((self.rows, self.cols), np.uint8)
        self._last: np.ndarray | None = None

    # ------------------------------------------------------------------ writing
    def _px(self, xy: np.ndarray) -> np.ndarray:
        # cell (c, r) has its centre at ox + (c + 0.5) * cell: OpenCV puts integer coordinates
        # at pixel centres; 4 fractional bits
        c = (xy[:, 0] - self.ox) / self.cell_m - 0.5
        r = (xy[:, 1] - self.oy) / self.cell_m - 0.5
        return np.round(np.stack([c, r], axis=1) * 16).astype(np.int32)

    def sweep(self, bar: np.ndarray | None, min_step_m: float = 0.04) -> None:
        """Record the bar at a new position; the area swept since the last call is cut.

        Parameters
        ----------
        bar : ndarray, shape (2, 2), or None
            Bar end points (left, right), odometry frame, metres; None: the cutter is off
            (the next sweep starts afresh).
        min_step_m : float
            Positions closer than this to the last drawn one are merged (thin slivers would
            miss cell centres).
        """
        if bar is None:
            self._last = None
            return
        bar = np.asarray(bar, float)
        # OpenCV fills the pixels on the polygon's outline too: pull the bar's ends in by half
        # a cell so that the map's cut edge is not biased into the crop
        u = bar[0] - bar[1]
        n = float(np.hypot(*u))
        if n > self.cell_m:
            u = u / n * (self.cell_m / 2.0)
            bar = np.array([bar[0] - u, bar[1] + u])
        if self._last is None:
            self._last = bar.copy()
            return
        if max(np.hypot(*(bar[0] - self._last[0])), np.hypot(*(bar[1] - self._last[1]))) < min_step_m:
            return
        quad = np.array([self._last[0], self._last[1], bar[1], bar[0]])
        cv2.fillConvexPoly(self.cut, self._px(quad), 1, lineType=cv2.LINE_8, shift=4)
        self._last = bar.copy()

    # ------------------------------------------------------------------ reading
    def uncut(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """True where (x, y) is inside the field and not cut yet (bool array)."""
        x = np.asarray(x, float)
        y = np.asarray(y, float)
        x0, y0, x1, y1 = self.field
        c = np.floor((x - self.ox) / self.cell_m).astype(np.int64)
        r = np.floor((y - self.oy) / self.cell_m).astype(np.int64)
        ok = (x >= x0) & (x <= x1) & (y >= y0) & (y <= y1)
        cut = self.cut[np.clip(r, 0, self.rows - 1), np.clip(c, 0, self.cols - 1)] > 0
        return ok & ~cut

    def end_ahead(self, bar_centre: tuple[float, float], heading_rad: float, half_width_m: float,
                  max_m: float = 60.0, step_m: float = 0.02, max_gap_m: float = 0.5) -> float | None:
        """Distance along ``heading_rad`` from ``bar_centre`` to the end of the uncut crop in
        the corridor of half width ``half_width_m``, metres; None when there is no uncut crop
        ahead.

        The crop is the block that starts at the first sample with at least half of the
        corridor uncut and goes on across gaps shorter than ``max_gap_m`` (a ragged end); a
        sliver left standing beyond an earlier lap's strip is not this run's crop.
        """
        return corridor_end(self.uncut, bar_centre, heading_rad, half_width_m, max_m, step_m, max_gap_m)

    def edge_lateral(self, pose: Pose2D, forward_m: np.ndarray, lat_from_m: float, lat_to_m: float,
                     step_m: float = 0.02, run: int = 3) -> np.ndarray:
        """Lateral position (vehicle frame, + left) of the cut/uncut edge at each forward
        distance: the first uncut sample met scanning from ``lat_from_m`` towards
        ``lat_to_m`` (``run`` in a row); NaN where there is none."""
        lats = np.arange(lat_from_m, lat_to_m, -step_m if lat_to_m < lat_from_m else step_m)
        F, La = np.meshgrid(np.asarray(forward_m, float), lats, indexing="ij")
        c, s = math.cos(pose.heading_rad), math.sin(pose.heading_rad)
        x = pose.x_m + c * F - s * La
        y = pose.y_m + s * F + c * La
        u = self.uncut(x, y).astype(np.int16)
        k = np.cumsum(u, axis=1)
        k[:, run:] = k[:, run:] - k[:, :-run]
        hit = k >= run
        out = np.full(F.shape[0], np.nan)
        any_hit = hit.any(axis=1)
        first = np.argmax(hit, axis=1) - (run - 1)
        out[any_hit] = lats[np.clip(first[any_hit], 0, lats.size - 1)]
        return out


def corridor_end(uncut, bar_centre: tuple[float, float], heading_rad: float, half_width_m: float,
                 max_m: float = 60.0, step_m: float = 0.02, max_gap_m: float = 0.5) -> float | None:
    """End of the block of uncut crop ahead in a corridor (see `CutMap.end_ahead`).

    ``uncut(x, y) -> bool array`` is any point test (the navigator's map, the simulator's
    world), so that the navigator and the simulator's truth metric use one definition.
    """
    ux, uy = math.cos(heading_rad), math.sin(heading_rad)
    s = np.arange(-0.3, max_m, step_m)
    lat = np.linspace(-half_width_m, half_width_m, 7)
    S, La = np.meshgrid(s, lat, indexing="ij")
    x = bar_centre[0] + S * ux - La * uy
    y = bar_centre[1] + S * uy + La * ux
    idx = np.flatnonzero(np.asarray(uncut(x, y)).mean(axis=1) >= 0.5)
    if idx.size == 0:
        return None
    gaps = np.flatnonzero(np.diff(idx) * step_m > max_gap_m)
    last = idx[gaps[0]] if gaps.size else idx[-1]
    return float(s[last] + step_m / 2)
