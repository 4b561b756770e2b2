"""The field world: a raster of standing crop volume, ground appearance and harvest state.

World frame: x east, y north, z up, metres. The field is x in [0, L], y in [0, W]; a gap
(path or bund) of ``field.gap_m`` surrounds it, and neighbouring fields (standing wheat,
stubble, bare land or nothing) lie beyond the gap on each side.

Everything is held on one raster of ``cell_m`` cells (row = y, column = x). Per cell:

- ``height``: top of the volume standing on the cell, metres (crop, weeds, unripe plants,
  stubble tufts, straw heaps, the bund); 0 = bare ground.
- ``cls``: what the cell is (`CLASS_NAMES`).
- ``colour``: BGR float32 appearance of the cell's top surface (ears, stubble, straw, soil).
- ``standing`` (own field ripe crop not yet cut) and ``cut_count`` (passes of the cutter).

Plants are placed at random (not in rows): the stand's height, colour and edge raggedness
come from seeded noise, and the cells under it hold the post-harvest look (stubble tufts and
lying straw) that `World.cut` reveals.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import cv2
import numpy as np
import shapely
from shapely.geometry import Polygon, box

from wheatnav.sim.textures import fbm, hsv_to_bgr, value_noise

SKY, SOIL, STUBBLE, STRAW, WEED, UNRIPE, CROP, NEIGHBOUR_CROP, BACKGROUND = range(9)
CLASS_NAMES = ("sky", "soil", "stubble", "straw", "weed", "unripe", "crop", "neighbour_crop", "background")
RIPE_CLASSES = (CROP, NEIGHBOUR_CROP)
MAX_CELLS = 60_000_000


class CutResult(NamedTuple):
    """Outcome of one `World.cut`: newly harvested ripe-crop area and area cut again, m^2."""

    area_cut_m2: float
    area_recut_m2: float


@dataclass(frozen=True)
class GridGeometry:
    """Raster geometry: cell (row i, col j) covers x in [x0 + j c, x0 + (j+1) c), y likewise."""

    x0_m: float
    y0_m: float
    cell_m: float
    rows: int
    cols: int

    def world_to_grid(self, x, y):
        """Integer (rows, cols) of the cells containing world points (may lie outside the grid)."""
        x = np.asarray(x, np.float64)
        y = np.asarray(y, np.float64)
        return (np.floor((y - self.y0_m) / self.cell_m).astype(np.int64),
                np.floor((x - self.x0_m) / self.cell_m).astype(np.int64))

    def grid_to_world(self, rows, cols):
        """World (x, y) of cell centres, metres."""
        rows = np.asarray(rows, np.float64)
        cols = np.asarray(cols, np.float64)
        return self.x0_m + (cols + 0.5) * self.cell_m, self.y0_m + (rows + 0.5) * self.cell_m


class CoverageGrid(NamedTuple):
    """Harvest state: ``standing`` (rows, cols) bool ripe crop left, ``cut_count`` uint8, geometry."""

    standing: np.ndarray
    cut_count: np.ndarray
    geometry: GridGeometry


@dataclass(frozen=True)
class Appearance:
    """Seeded appearance of a world (colours BGR in [0, 1])."""

    crop_bgr: tuple
    neighbour_bgr: tuple
    soil_bgr: tuple
    path_bgr: tuple
    straw_bgr: tuple
    weed_bgr: tuple
    unripe_bgr: tuple


class World:
    """Mutable field state; build with `World.from_scenario`."""

    def __init__(self) -> None:  # use from_scenario
        self.version = 0
        self.changes: list[tuple[int, int, int, int]] = []  # dirty (r0, r1, c0, c1) rects, in order

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_scenario(cls, scn) -> World:
        """Build the world for a `Scenario` (deterministic in ``scn.seed``)."""
        self = cls()
        f = scn.field
        c = float(f.cell_m)
        L, W, g = float(f.length_m), float(f.width_m), float(f.gap_m)
        m = g + float(f.neighbour_depth_m)
        cols = int(math.ceil((L + 2 * m) / c))
        rows = int(math.ceil((W + 2 * m) / c))
        if rows * cols > MAX_CELLS:
            raise ValueError(f"field.cell_m = {c}: world raster {rows}x{cols} too large; use a larger cell_m")
        self.scenario = scn
        self.cell_m = c
        self.length_m, self.width_m, self.gap_m = L, W, g
        self.geometry = GridGeometry(-m, -m, c, rows, cols)
        self.field_polygon = box(0.0, 0.0, L, W)
        rng = np.random.default_rng([int(scn.seed), 0x57EA7])
        self.appearance = _appearance(scn, rng)
        self._build(scn, rng)
        return self

    def _build(self, scn, rng: np.random.Generator) -> None:
        geo = self.geometry
        R, C, c = geo.rows, geo.cols, geo.cell_m
        ap = self.appearance
        xs = (geo.x0_m + (np.arange(C) + 0.5) * c).astype(np.float32)
        ys = (geo.y0_m + (np.arange(R) + 0.5) * c).astype(np.float32)
        X, Y = np.meshgrid(xs, ys)
        L, W, g = self.length_m, self.width_m, self.gap_m
        cm = 0.01 / c  # cells per cm
        # --- regions: field interior, gap ring, neighbour strips
        infield = (X >= 0) & (X < L) & (Y >= 0) & (Y < W)
        self.infield = infield
        outside = ~infield
        d_out = np.maximum(np.maximum(-X, X - L), np.maximum(-Y, Y - W))  # Chebyshev distance outside
        in_gap = outside & (d_out < g)
        beyond = outside & ~in_gap
        north = beyond & (Y >= W + g)
        south = beyond & (Y < -g)
        east = beyond & ~north & ~south & (X >= L)
        west = beyond & ~north & ~south & (X < 0)

        # --- soil everywhere: base colour, fbm texture, moisture, clods
        s = scn.soil
        tex = fbm(rng, (R, C), 40 * cm * 10, octaves=6)  # ~40 cm features down to cells
        fine = value_noise(rng, (R, C), 1.5) - 0.5
        moist = value_noise(rng, (R, C), 300 * cm) * value_noise(rng, (R, C), 120 * cm)
        moist = np.clip((moist - (0.45 - 0.35 * s.moisture)) * 3.0, 0, 1) * s.moisture
        lum = 1.0 + 0.07 * (0.4 + s.roughness) * tex + 0.18 * s.roughness * fine - 0.35 * moist
        colour = np.empty((R, C, 3), np.float32)
        soil = np.asarray(ap.soil_bgr, np.float32)
        colour[:] = soil
        colour *= lum[..., None]
        # clods: small lumps lit on the sun-facing side; drawn as blobs of brighter/darker soil
        n_clods = min(int(s.clods * 30.0 * R * C * c * c), 60_000)  # ~30 clods per m^2 at clods = 1
        cx = rng.integers(0, C, n_clods)
        cy = rng.integers(0, R, n_clods)
        cr = np.clip(rng.gamma(2.0, 0.8 * cm * 1.5, n_clods), 0.5, 8 * cm).astype(np.float32)
        clod = np.zeros((R, C), np.float32)
        for x0, y0, rr in zip(cx[:60000], cy[:60000], cr[:60000], strict=False):
            r = int(round(rr))
            cv2.circle(clod, (int(x0), int(y0)), max(r, 1), 1.0, -1)
            cv2.circle(clod, (int(x0) + max(1, r // 2), int(y0) - max(1, r // 2)), max(r // 2, 1), -0.7, -1)
        colour *= _rep3(1.0 + 0.10 * clod)
        # path: compacted, lighter and smoother; ploughed neighbours: darker furrows
        path = np.asarray(ap.path_bgr, np.float32)
        gap_col = _tinted(path, 1.0 + 0.05 * tex + 0.06 * fine)
        colour[in_gap] = gap_col[in_gap]
        height = np.zeros((R, C), np.float32)
        klass = np.full((R, C), SOIL, np.uint8)

        f = scn.field
        if f.gap_kind == "bund" and g > 0:
            # raised earth ridge along the middle of the gap (cosine profile, <= 0.8 m wide)
            half = min(0.4, g / 2.0)
            dmid = np.abs(d_out - g / 2.0)
            ridge = np.where(outside & (dmid < half), np.cos(np.clip(dmid / half, 0, 1) * math.pi / 2), 0.0)
            height = np.maximum(height, (f.bund_height_m * ridge).astype(np.float32))
            colour = np.where((ridge > 0)[..., None], colour * (0.95 + 0.1 * ridge[..., None]), colour)

        # --- standing crop of this field: random plants -> ragged heights, colour variety
        cr_ = scn.crop
        hmin, hmax = cr_.height_min_m, cr_.height_max_m
        hf = value_noise(rng, (R, C), 250 * cm) * 0.7 + 0.3 * value_noise(rng, (R, C), 60 * cm)
        plant = value_noise(rng, (R, C), 3.0 * cm * 2)  # plant clumps a few cm across
        crop_h = hmin + (hmax - hmin) * np.clip(hf, 0, 1) + 0.025 * (plant - 0.5) + 0.008 * (fine + 0.5)
        crop_h = np.clip(crop_h, 0.2, 1.6).astype(np.float32)
        tint = fbm(rng, (R, C), 150 * cm, octaves=5)
        crop_var = (1.0 + 0.06 * tint + 0.12 * (plant - 0.5)).astype(np.float32)
        crop_col = _tinted(ap.crop_bgr, crop_var)
        # ragged field edge: plants within a few cm of the boundary are sparse
        edge_d = np.minimum(np.minimum(X, L - X), np.minimum(Y, W - Y))
        rag = value_noise(rng, (R, C), 4 * cm) * 0.06
        crop_here = infield & (edge_d > rag)
        # lodged patches (flattened crop)
        if cr_.lodging_fraction > 0:
            lod = value_noise(rng, (R, C), 200 * cm) > (1.0 - cr_.lodging_fraction * 1.2)
            crop_h = np.where(lod & crop_here, crop_h * 0.4, crop_h)

        # --- post-harvest look of the field (revealed by cut): stubble tufts, lying straw
        st = scn.stubble
        cut_h = np.zeros((R, C), np.float32)
        cut_cls = np.full((R, C), SOIL, np.uint8)
        cut_col = colour.copy()
        tuft = (value_noise(rng, (R, C), 1.2) < st.density * 0.9) & (rng.random((R, C)) < 0.8)
        tuft_h = rng.uniform(st.height_min_m, st.height_max_m, (R, C)).astype(np.float32)
        cut_h = np.where(tuft, tuft_h, 0.0).astype(np.float32)
        cut_cls[tuft] = STUBBLE
        straw = np.asarray(ap.straw_bgr, np.float32)
        cut_col *= np.float32(0.97)
        # a tuft's cell keeps the ground's colour: its top is the ground seen between the cut
        # stems, and the renderer draws the pale stems on the tuft's sides
        # lying straw: strokes in windrows parallel to the nearest field edge + scattered + heaps
        straw_mask = np.zeros((R, C), np.float32)
        cover = st.straw_cover
        if cover > 0:
            near_x = np.minimum(X, L - X) < np.minimum(Y, W - Y)  # nearer the west/east edge
            scatter = value_noise(rng, (R, C), 80 * cm) > (1.0 - 0.6 * cover)
            wind = np.zeros((R, C), bool)
            if st.windrows:
                spacing = rng.uniform(1.6, 2.4)
                dd = np.where(near_x, np.minimum(X, L - X), np.minimum(Y, W - Y))
                wob = 0.15 * (value_noise(rng, (R, C), 100 * cm) - 0.5)
                phase = np.mod(dd + wob, spacing) / spacing
                wind = np.abs(phase - 0.5) < 0.12 + 0.1 * cover
            region = infield & (scatter | wind)
            straw_mask = _straw_strokes(rng, region, near_x, c, cover)
        heap_h = np.zeros((R, C), np.float32)
        for _ in range(int(st.heaps)):
            hx = rng.uniform(1.0, max(1.1, L - 1.0))
            hy = rng.uniform(1.0, max(1.1, W - 1.0))
            hr = rng.uniform(0.3, 0.6)
            top = rng.uniform(0.2, 0.4)
            sl = _bbox_slices(geo, hx - 1.4 * hr, hx + 1.4 * hr, hy - 1.4 * hr, hy + 1.4 * hr)
            d = np.hypot(X[sl] - hx, Y[sl] - hy) / hr * (1 + 0.25 * (fine[sl] + 0.5))
            heap_h[sl] = np.maximum(heap_h[sl], np.where(d < 1, top * np.sqrt(np.clip(1 - d * d, 0, 1)), 0))
        straw_mask = np.maximum(straw_mask, (heap_h > 0).astype(np.float32))
        smask = (straw_mask > 0.3) & infield
        straw_lum = 0.85 + 0.3 * straw_mask[..., None] * (0.8 + 0.4 * rng.random((R, C, 1), dtype=np.float32))
        cut_col[smask] = straw[None, :] * straw_lum[smask]
        cut_h = np.where(smask, np.maximum(cut_h * 0.5, 0.01 + 0.03 * straw_mask), cut_h)
        cut_h = np.maximum(cut_h, heap_h).astype(np.float32)
        cut_cls[smask] = STRAW

        # --- weeds and the unripe patch (inside the field, near corners)
        w = scn.weeds
        corners = [(0.0, 0.0), (L, 0.0), (0.0, W), (L, W)]
        weed = np.zeros((R, C), bool)
        for i in range(int(w.patches)):
            if i < 4 or rng.random() < 0.5:
                cx0, cy0 = corners[int(rng.integers(0, 4))]
                px = np.clip(cx0 + rng.uniform(-3, 3), 0.3, L - 0.3)
                py = np.clip(cy0 + rng.uniform(-3, 3), 0.3, W - 0.3)
            else:  # along an edge
                if rng.random() < 0.5:
                    px, py = rng.uniform(0, L), rng.choice([rng.uniform(0, 1.5), W - rng.uniform(0, 1.5)])
                else:
                    px, py = rng.choice([rng.uniform(0, 1.5), L - rng.uniform(0, 1.5)]), rng.uniform(0, W)
            pr = w.radius_m * rng.uniform(0.6, 1.4)
            sl = _bbox_slices(geo, px - 1.3 * pr, px + 1.3 * pr, py - 1.3 * pr, py + 1.3 * pr)
            shp = X[sl].shape
            d = np.hypot(X[sl] - px, Y[sl] - py) / pr + 0.35 * (value_noise(rng, shp, 30 * cm) - 0.5)
            weed[sl] |= infield[sl] & (d < 1.0) & (rng.random(shp) < 0.75)
        unripe = np.zeros((R, C), bool)
        if cr_.unripe_patch:
            cx0, cy0 = corners[int(rng.integers(0, 4))]
            ux = np.clip(cx0 + math.copysign(rng.uniform(0.8, 2.5), L / 2 - cx0), 0, L)
            uy = np.clip(cy0 + math.copysign(rng.uniform(0.8, 2.5), W / 2 - cy0), 0, W)
            d = np.hypot(X - ux, Y - uy) / cr_.unripe_radius_m + 0.3 * (value_noise(rng, (R, C), 40 * cm) - 0.5)
            # a soft border: unripe plants thin out among the ripe ones over the outer third
            unripe = crop_here & (d + 0.35 * rng.random((R, C), dtype=np.float32) < 1.0)
        weed_h = np.clip(w.height_m * (0.5 + value_noise(rng, (R, C), 8 * cm)) + rng.normal(0, 0.04, (R, C)), 0.03, 1.3)
        weed_col = _tinted(ap.weed_bgr, 0.75 + 0.5 * value_noise(rng, (R, C), 3 * cm))
        # gap weeds and grass
        gap_weed = in_gap & (value_noise(rng, (R, C), 20 * cm) < 0.35 * w.in_gap) & (rng.random((R, C)) < 0.6)
        gap_weed &= ~(height > 0.05)

        # --- neighbours
        nb_crop = np.zeros((R, C), bool)
        nb_stub = np.zeros((R, C), bool)
        nb_bare = np.zeros((R, C), bool)
        for region, kind in ((north, f.neighbour_north), (south, f.neighbour_south),
                             (east, f.neighbour_east), (west, f.neighbour_west)):
            if kind == "wheat":
                nb_crop |= region
            elif kind == "stubble":
                nb_stub |= region
            elif kind == "bare":
                nb_bare |= region
        if nb_bare.any():
            furrow = 0.85 + 0.12 * np.sin(X * 2 * math.pi / 0.3 + 2 * tex)
            colour[nb_bare] = (colour * (furrow[..., None] * 0.9))[nb_bare]
        # ragged neighbour edge facing the gap
        nb_edge = d_out - g
        nb_crop &= nb_edge > rag
        nb_h = np.clip(crop_h * rng.uniform(0.9, 1.1) + 0.05 * (value_noise(rng, (R, C), 300 * cm) - 0.5), 0.2, 1.6)
        nb_col = _tinted(ap.neighbour_bgr, crop_var)

        # --- assemble current state
        self.crop_mask0 = crop_here & ~weed & ~unripe
        height = np.where(nb_stub, cut_h, height)
        colour[nb_stub] = (cut_col)[nb_stub]
        klass = np.where(nb_stub, cut_cls, klass)
        height = np.where(gap_weed, np.clip(weed_h * 0.25, 0.03, 0.15), height)
        klass = np.where(gap_weed, WEED, klass)
        colour[gap_weed] = (weed_col * 0.9)[gap_weed]
        # inside the field before harvest: soil under a sparse ragged edge, else crop/weed/unripe
        height = np.where(infield, 0.0, height)
        height = np.where(self.crop_mask0, crop_h, height)
        klass = np.where(self.crop_mask0, CROP, klass)
        colour[self.crop_mask0] = crop_col[self.crop_mask0]
        height = np.where(weed, weed_h, height)
        klass = np.where(weed, WEED, klass)
        colour[weed] = (weed_col)[weed]
        unr_col = _tinted(ap.unripe_bgr, 1.0 + 0.1 * tint)
        height = np.where(unripe, crop_h * 0.93, height)
        klass = np.where(unripe, UNRIPE, klass)
        colour[unripe] = (unr_col)[unripe]
        height = np.where(nb_crop, nb_h, height)
        klass = np.where(nb_crop, NEIGHBOUR_CROP, klass)
        colour[nb_crop] = (nb_col)[nb_crop]

        self.height = np.ascontiguousarray(height, np.float32)
        self.cls = np.ascontiguousarray(klass, np.uint8)
        # colours are designed in display space; the renderer lights and tone-maps linear values
        self.colour = cv2.pow(np.clip(colour, 0, 1.5).astype(np.float32), 2.2)
        self._cut_height = cut_h.astype(np.float32)
        self._cut_cls = cut_cls
        self._cut_colour = cv2.pow(np.clip(cut_col, 0, 1.5).astype(np.float32), 2.2)
        self.standing = self.crop_mask0.copy()
        self.cut_count = np.zeros((R, C), np.uint8)
        self.crop_area_m2 = float(self.standing.sum()) * c * c
        if st.precut_fraction > 0:
            self.cut(box(-0.01, -0.01, L + 0.01, W * st.precut_fraction))
            self.cut_count[:] = 0
            self.version = 0

    # ------------------------------------------------------------------ queries
    def standing_area_m2(self) -> float:
        """Ripe crop of this field still standing, m^2."""
        return float(self.standing.sum()) * self.cell_m * self.cell_m

    def coverage_grid(self) -> CoverageGrid:
        """Copies of the harvest state: standing (bool), cut_count (uint8), and the grid geometry."""
        return CoverageGrid(self.standing.copy(), self.cut_count.copy(), self.geometry)

    def world_to_grid(self, x, y):
        """See `GridGeometry.world_to_grid`."""
        return self.geometry.world_to_grid(x, y)

    def grid_to_world(self, rows, cols):
        """See `GridGeometry.grid_to_world`."""
        return self.geometry.grid_to_world(rows, cols)

    # ------------------------------------------------------------------ harvest
    def cut(self, polygon) -> CutResult:
        """Harvest every field cell whose centre lies inside ``polygon``.

        Parameters
        ----------
        polygon : shapely Polygon or array_like, shape (N, 2)
            Area swept by the cutter, world metres.

        Returns
        -------
        CutResult
            ``area_cut_m2``: ripe standing crop harvested by this call; ``area_recut_m2``:
            field cells under the polygon that had been cut before (cut twice), m^2.
        """
        if not isinstance(polygon, Polygon):
            pts = np.asarray(polygon, dtype=np.float64)
            if pts.ndim != 2 or pts.shape[1] != 2 or len(pts) < 3 or not np.all(np.isfinite(pts)):
                raise ValueError(f"cut polygon: expected an (N>=3, 2) array of finite metres, got shape {pts.shape}")
            polygon = Polygon(pts)
        if polygon.is_empty or polygon.area == 0:
            return CutResult(0.0, 0.0)
        geo = self.geometry
        c = geo.cell_m
        minx, miny, maxx, maxy = polygon.bounds
        r0 = max(0, int(math.floor((miny - geo.y0_m) / c - 0.5)))
        r1 = min(geo.rows, int(math.ceil((maxy - geo.y0_m) / c + 0.5)))
        c0 = max(0, int(math.floor((minx - geo.x0_m) / c - 0.5)))
        c1 = min(geo.cols, int(math.ceil((maxx - geo.x0_m) / c + 0.5)))
        if r0 >= r1 or c0 >= c1:
            return CutResult(0.0, 0.0)
        xs = geo.x0_m + (np.arange(c0, c1) + 0.5) * c
        ys = geo.y0_m + (np.arange(r0, r1) + 0.5) * c
        X, Y = np.meshgrid(xs, ys)
        inside = shapely.contains_xy(polygon, X, Y) & self.infield[r0:r1, c0:c1]
        if not inside.any():
            return CutResult(0.0, 0.0)
        sl = (slice(r0, r1), slice(c0, c1))
        cnt = self.cut_count[sl]
        new_ripe = inside & self.standing[sl]
        recut = inside & (cnt > 0)
        first = inside & (cnt == 0)
        self.height[sl][first] = self._cut_height[sl][first]
        self.cls[sl][first] = self._cut_cls[sl][first]
        self.colour[sl][first] = self._cut_colour[sl][first]
        self.standing[sl][inside] = False
        cnt[inside] = np.minimum(cnt[inside].astype(np.int16) + 1, 255).astype(np.uint8)
        if first.any():
            self.version += 1
            self.changes.append((r0, r1, c0, c1))
        a = c * c
        return CutResult(float(new_ripe.sum()) * a, float(recut.sum()) * a)


def _tinted(bgr, factor) -> np.ndarray:
    """``bgr`` (3,) times a per-cell ``factor`` (rows, cols) -> (rows, cols, 3) float32 (cv2: numpy
    broadcasting over a trailing axis of 3 is slow on large rasters)."""
    f = np.asarray(factor, np.float32)
    return cv2.merge([f * np.float32(b) for b in bgr])


def _rep3(factor) -> np.ndarray:
    f = np.asarray(factor, np.float32)
    return cv2.merge([f, f, f])


def _bbox_slices(geo: GridGeometry, x0: float, x1: float, y0: float, y1: float):
    """Row/column slices of the cells overlapping the box (clipped to the grid)."""
    c = geo.cell_m
    r0 = max(0, int((y0 - geo.y0_m) / c))
    r1 = min(geo.rows, int((y1 - geo.y0_m) / c) + 1)
    c0 = max(0, int((x0 - geo.x0_m) / c))
    c1 = min(geo.cols, int((x1 - geo.x0_m) / c) + 1)
    return slice(r0, max(r0, r1)), slice(c0, max(c0, c1))


def _straw_strokes(rng, region: np.ndarray, near_x: np.ndarray, c: float, cover: float) -> np.ndarray:
    """Lying straws as thin strokes (mostly along the windrow direction) inside ``region``; float32 [0,1]."""
    R, C = region.shape
    out = np.zeros((R, C), np.float32)
    idx = np.flatnonzero(region)
    if idx.size == 0:
        return out
    area_m2 = idx.size * c * c
    n = int(min(60_000, area_m2 * 60 * (0.5 + cover)))
    pick = rng.choice(idx, size=n)
    ry, rx = np.divmod(pick, C)
    along_y = near_x[ry, rx]
    ang = rng.normal(0.0, 0.5, n) + np.where(along_y, math.pi / 2, 0.0)
    ln = rng.uniform(0.1, 0.35, n) / c
    b = rng.uniform(0.5, 1.0, n)
    dx = np.cos(ang) * ln * 8
    dy = np.sin(ang) * ln * 8
    for i in range(n):
        x0, y0 = rx[i] * 16, ry[i] * 16
        cv2.line(out, (int(x0 - dx[i]), int(y0 - dy[i])), (int(x0 + dx[i]), int(y0 + dy[i])),
                 float(b[i]), 1, cv2.LINE_8, 4)
    out = np.maximum(out, region * 0.35 * (rng.random((R, C), dtype=np.float32) < 0.5))
    return out


def _appearance(scn, rng: np.random.Generator) -> Appearance:
    j = scn.crop.hue_jitter
    ripe = scn.crop.ripeness
    # ripe wheat: golden (hue ~40 deg); less ripe -> toward yellow-green
    crop_h = 41.0 + rng.uniform(-7, 7) * j + (1 - ripe) * 25
    crop_s = 0.47 + rng.uniform(-0.16, 0.12) * j + (1 - ripe) * 0.1
    crop_v = 0.84 + rng.uniform(-0.12, 0.08) * j
    crop = hsv_to_bgr(crop_h, crop_s, crop_v)
    nb = hsv_to_bgr(crop_h + rng.uniform(-4, 4), crop_s * rng.uniform(0.9, 1.1), crop_v * rng.uniform(0.92, 1.05))
    sim = scn.soil.similarity
    # dry loess/loam: brown-grey; similarity pulls hue/sat/value toward the crop
    soil_h0 = rng.uniform(18, 38)
    soil_s0 = rng.uniform(0.18, 0.42)
    soil_v0 = rng.uniform(0.5, 0.75)
    # the crop's rendered mean is darker than its cell colour (shade between ears and stems),
    # so similarity 1 aims at that mean rather than at the ear colour itself
    soil_h = soil_h0 + (crop_h - 2 - soil_h0) * sim
    soil_s = soil_s0 + (crop_s * 0.95 - soil_s0) * sim
    soil_v = soil_v0 + (crop_v * 0.8 - soil_v0) * sim
    soil = hsv_to_bgr(soil_h, soil_s, soil_v)
    path = hsv_to_bgr(soil_h + 2 * (1 - sim), soil_s * (0.8 + 0.2 * sim), min(1.0, soil_v * (1.1 - 0.1 * sim)))
    straw = hsv_to_bgr(crop_h + rng.uniform(0, 6), crop_s * 0.6, min(1.0, crop_v * 1.08))
    weed = hsv_to_bgr(rng.uniform(70, 100), rng.uniform(0.45, 0.7), rng.uniform(0.35, 0.55))
    unripe = hsv_to_bgr(rng.uniform(62, 85), rng.uniform(0.45, 0.65), rng.uniform(0.5, 0.7))
    return Appearance(*(tuple(float(v) for v in col) for col in (crop, nb, soil, path, straw, weed, unripe)))
