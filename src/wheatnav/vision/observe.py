"""Per-frame crop observation: the standing-crop mask and what navigation needs from it."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, replace
from functools import lru_cache

import cv2
import numpy as np

from wheatnav.camera import CameraModel
from wheatnav.vision import _kernels, fast, stages
from wheatnav.vision.profile import Profile, load_profile

DebugHook = Callable[[str, np.ndarray], None]

#: Names of the images a debug hook receives, in order.
STAGE_NAMES = ("work_image", "hue_wedge", "colour_candidates", "colour_mask", "stalks", "joined", "region", "mask")


@dataclass(frozen=True)
class CropObservation:
    """What one camera frame says about the standing crop.

    Attributes
    ----------
    mask : ndarray, (rows, cols) uint8
        255 where the line of sight meets the standing ripe crop (the stand as a region).
    crop_fraction : float
        Share of the image that is standing crop, [0, 1].
    crop_seen : bool
        ``crop_fraction >= geometry.min_crop_fraction``.
    centroid_x : float or None
        Mask centroid column, -1 (left image edge) .. +1 (right edge); None without crop.
    steering_error : float
        The paper's steering error in [-1, 1]: 0 when the centroid is at the image centre,
        positive when it is right of it; 0.0 without crop.
    top_rows, bottom_rows : ndarray, (cols,) int16
        First and last crop row of each column, -1 where the column has none.
    apparent_height_px : float or None
        Median crop height (bottom - top + 1) over the straight-ahead columns, pixels.
    crop_distance_m : float or None
        Ground distance from the camera to the nearest standing crop straight ahead, metres
        (the foot of the crop; when the crop reaches the image bottom, the distance of the
        bottom row: the crop is at most that far).
    edge_offset_m, edge_angle_deg : float or None
        The cut/uncut edge (left boundary of the crop) as a ground line in the vehicle frame:
        lateral offset at the camera's foot point (+ left, metres), angle against the heading
        (+ counter-clockwise, degrees).
    edge_end_m : float or None
        Forward ground distance from the camera to the far end of the seen edge, metres.
    end_of_field : bool
        Single-frame cue: the standing crop ahead ends less than ``geometry.end_distance_m``
        in front of the camera (only the gap, a farther field or nothing beyond).
    soil_threshold : float
        The crop-versus-soil threshold used on this frame (score units).
    """

    mask: np.ndarray
    crop_fraction: float
    crop_seen: bool
    centroid_x: float | None
    steering_error: float
    top_rows: np.ndarray
    bottom_rows: np.ndarray
    apparent_height_px: float | None
    crop_distance_m: float | None
    edge_offset_m: float | None
    edge_angle_deg: float | None
    edge_end_m: float | None
    end_of_field: bool
    soil_threshold: float

    def to_json(self) -> dict:
        """The scalar fields as a JSON-ready dict."""
        def r(v, n=4):
            return None if v is None else round(float(v), n)
        return {
            "crop_fraction": r(self.crop_fraction, 5),
            "crop_seen": bool(self.crop_seen),
            "centroid_x": r(self.centroid_x),
            "steering_error": r(self.steering_error),
            "apparent_height_px": r(self.apparent_height_px, 2),
            "crop_distance_m": r(self.crop_distance_m, 3),
            "edge_offset_m": r(self.edge_offset_m, 3),
            "edge_angle_deg": r(self.edge_angle_deg, 2),
            "edge_end_m": r(self.edge_end_m, 3),
            "end_of_field": bool(self.end_of_field),
        }


# ----------------------------------------------------------------------------- mask
@lru_cache(maxsize=1)
def _default_profile() -> Profile:
    # the embedded default, parsed once (a frozen Profile; parsing the TOML costs more than
    # the whole pipeline)
    return load_profile(None)


def _segment(image_bgr, camera, prof, debug, use_lines=True):
    stages._check_bgr(image_bgr, min_px=2)
    rows, cols = image_bgr.shape[:2]
    cam = camera if (camera.width, camera.height) == (cols, rows) else camera.scaled(cols, rows)
    work = fast.bgr_to_work(image_bgr, prof.region.work_width_px, checked=True)
    scale = work.shape[1] / cols
    if debug is not None:
        debug("work_image", work)
    # (stages.bgr_to_hsv without its input check: the working image is a BGR uint8 image)
    hsv = cv2.cvtColor(work, cv2.COLOR_BGR2HSV_FULL)
    colour, thr = fast.colour_mask(hsv, prof.colour, debug, work)
    limits = None
    textured = None
    if use_lines and prof.lines.shade_soil_cut and prof.lines.min_contrast > 0:
        # the shadow test's texture, every pixel: cuts cast shadows on soil out of the colour
        # mask here and gates the stalks below (= fast.textured_stalks)
        textured, colour = fast.texture_and_soil_cut(hsv, colour, prof.colour, prof.lines.min_contrast,
                                                     prof.lines.contrast_window_px)
    if use_lines:
        limits = stages.length_limits_px(cam, work.shape[0], work.shape[1], prof.lines)
        stalks = fast.banded_vertical_lines(colour, limits, prof.lines.tilt_deg, prof.lines.gap_px)
        if prof.lines.texture_ratio > 0:
            # a stalk is a line in the picture too: keep runs where the frame has vertical
            # texture nearby (a uniform shadow or blob in the colour mask is no stand)
            tex = stages.vertical_texture(cv2.extractChannel(hsv, 2), replace(
                prof.colour, texture_ratio=prof.lines.texture_ratio))
            k = max(1, int(prof.lines.texture_reach_px) | 1)
            tex = cv2.dilate(tex, cv2.getStructuringElement(cv2.MORPH_RECT, (k, k)))
            stalks = cv2.bitwise_and(stalks, tex)
        if textured is not None:
            stalks = cv2.bitwise_and(stalks, textured)
        else:
            stalks = fast.textured_stalks(stalks, hsv, prof.lines.min_contrast, prof.lines.contrast_window_px)
    else:
        stalks = colour
    if debug is not None:
        debug("stalks", stalks)
    region = fast.stand_region(colour, stalks, prof.region, scale, debug,
                                 limits if use_lines else None)
    # the final closing fills gaps between stalks, not green plants (unripe wheat, weeds)
    if prof.colour.green_max_deg > 0:
        region = stages.drop_green(region, stages.green_plants(hsv, prof.colour))
    # green plants standing among the ripe crop (a patch's border, weeds in the stand), judged
    # against the ripe crop of the frame on the column-averaged colour
    region = fast.drop_green_among_crop(work, region, prof.colour)
    if debug is not None:
        debug("region", region)
    mask = fast.work_to_input(region, rows, cols)
    if debug is not None:
        debug("mask", mask)
    return mask, region, cam, thr


def segment(image_bgr: np.ndarray, camera: CameraModel, profile: Profile | None = None,
            debug: DebugHook | None = None, *, use_lines: bool = True) -> tuple[np.ndarray, float]:
    """The standing-crop mask of one frame (all stages), input resolution.

    Parameters
    ----------
    image_bgr : ndarray, (rows, cols, 3) uint8
    camera : CameraModel
        Scaled to the image size when its size differs.
    use_lines : bool
        False skips the vertical-line stage (the colour mask is closed into regions
        directly); for the evaluation baseline.

    Returns
    -------
    mask : ndarray, (rows, cols) uint8 {0, 255}
    soil_threshold : float
    """
    mask, _region, _cam, thr = _segment(image_bgr, camera, profile or _default_profile(), debug, use_lines)
    return mask, thr


# ----------------------------------------------------------------------------- geometry
def column_extents(mask: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """First and last nonzero row of each column of a mask.

    Returns
    -------
    top_rows, bottom_rows : ndarray, (cols,) int16, -1 where the column is empty.
    """
    stages._check_mask(mask)
    rows, cols = mask.shape
    if rows < 255:
        # column minimum / maximum of a row-index image: a few vectorised OpenCV calls
        # instead of two strided argmax passes
        idx = _row_index(rows, cols)
        on = cv2.compare(mask, 0, cv2.CMP_GT)
        # numpy's column reductions of a C-contiguous uint8 image run row by row in SIMD,
        # several times faster than cv2.reduce along dim 0 (same exact minima and maxima)
        top = cv2.bitwise_or(idx, cv2.bitwise_not(on)).min(axis=0)
        bot = cv2.bitwise_and(idx, on).max(axis=0)
        top = np.where(top == 255, -1, top.astype(np.int16) - 1).astype(np.int16)
        bot = (bot.astype(np.int16) - 1).astype(np.int16)
        return top, bot
    top = np.argmax(mask, axis=0)
    any_ = mask[top, np.arange(cols)] > 0
    bot = rows - 1 - np.argmax(mask[::-1], axis=0)
    top = np.where(any_, top, -1).astype(np.int16)
    bot = np.where(any_, bot, -1).astype(np.int16)
    return top, bot


@lru_cache(maxsize=16)
def _row_index(rows: int, cols: int) -> np.ndarray:
    # row number + 1 per pixel (1..rows; 0 and 255 are free for "none")
    idx = np.repeat(np.arange(1, rows + 1, dtype=np.uint8)[:, None], cols, axis=1)
    idx.setflags(write=False)
    return idx


@lru_cache(maxsize=32)
def _ahead_column(camera: CameraModel) -> float:
    # Column where the ground line straight ahead of the camera foot projects (yaw aware).
    _r, c = camera.ground_to_pixel(camera.forward_m + 4.0, camera.left_m)
    c = float(c)
    return c if math.isfinite(c) else (camera.width - 1) / 2.0


def _ground_distance(camera: CameraModel, rows, cols):
    x, y = camera.pixel_to_ground(np.asarray(rows, float), np.asarray(cols, float))
    return x - camera.forward_m, y - camera.left_m


@lru_cache(maxsize=4096)
def _ahead_distance(camera: CameraModel, row: float, col: float) -> float | None:
    # ground distance of one pixel; the crop foot's row repeats from frame to frame
    dx, dy = _ground_distance(camera, row, col)
    d = float(np.hypot(dx, dy))
    return d if math.isfinite(d) else None


def _line_lsq(x, y):
    # least-squares y = k x + c (np.polyfit's overhead is most of the cost at ~100 points)
    xm, ym = x.mean(), y.mean()
    return _line_lsq_centred(x - xm, y - ym, xm, ym)


def _line_lsq_centred(dx, dy, xm, ym):
    # `_line_lsq` once the points are centred on their means (xm, ym)
    sxx = float(np.dot(dx, dx))
    k = float(np.dot(dx, dy)) / sxx if sxx > 0 else 0.0
    return k, float(ym - k * xm)


@lru_cache(maxsize=1)
def _all_hypothesis_pairs() -> np.ndarray:
    # `_hypothesis_pairs` of every point count the edge fit can see (<= 160), one array
    out = np.zeros((161, 2, 64), np.int64)
    for n in range(1, 161):
        out[n] = _hypothesis_pairs(n)
    out.setflags(write=False)
    return out


@lru_cache(maxsize=32)
def _rows_below_horizon(camera: CameraModel, row_in: bytes) -> np.ndarray:
    # rows whose input row lies more than 2 rows below the horizon (the edge fit's rows)
    ok = np.frombuffer(row_in, np.float64) > camera.horizon_row() + 2
    ok.setflags(write=False)
    return ok


@lru_cache(maxsize=512)
def _hypothesis_pairs(n: int) -> np.ndarray:
    # The RANSAC draws depend only on the number of points (fixed seed): built once per n.
    pairs = np.random.default_rng(12345).integers(0, n, size=(2, 64))
    pairs.setflags(write=False)
    return pairs


def _fit_edge_points(dx, dy, max_angle_deg, inlier_m, min_points, corner_angle_deg=35.0):
    """RANSAC line through ground points; returns (offset, angle_deg, far_m, is_corner) or None.

    The left silhouette of a crop block whose end is near shows its vertical corner edge,
    which projects onto the ground as a ray from the camera foot point (offset ~ 0, steep):
    that is reported as a corner (no edge line) whose nearest point is the crop's end; so is
    any line steeper than ``corner_angle_deg`` (hypotheses up to ``max_angle_deg``).
    """
    n = dx.size
    if n < min_points:
        return None
    i, j = _hypothesis_pairs(n)
    ddx = dx[j] - dx[i]
    good = np.abs(ddx) >= 0.1
    i, j, ddx = i[good], j[good], ddx[good]
    if i.size == 0:
        return None
    k = (dy[j] - dy[i]) / ddx
    keep = np.abs(k) <= math.tan(math.radians(max_angle_deg))
    i, k = i[keep], k[keep]
    if i.size == 0:
        return None
    c0 = dy[i] - k * dx[i]
    # residuals of every point to every hypothesis at once: (hypotheses, points)
    res = np.abs(dy[None, :] - (c0[:, None] + k[:, None] * dx[None, :])) / np.sqrt(1 + k * k)[:, None]
    thr = inlier_m + 0.015 * dx
    # MSAC: truncated quadratic cost prefers the exact line over a slanted compromise
    cost = np.minimum(res, thr[None, :]) ** 2 / (thr[None, :] ** 2)
    best = int(np.argmin(cost.sum(axis=1)))
    sel = res[best] < thr
    if sel.sum() < min_points:
        return None
    for _ in range(2):
        xi, yi = dx[sel], dy[sel]
        if np.ptp(xi) < 0.1:
            return None
        kk, cc = _line_lsq(xi, yi)
        r2 = np.abs(dy - (cc + kk * dx)) / math.sqrt(1 + kk * kk)
        sel2 = r2 < thr
        if sel2.sum() < min_points:
            break
        sel = sel2
    xi, yi = dx[sel], dy[sel]
    if np.ptp(xi) < 0.1:
        return None
    kk, cc = _line_lsq(xi, yi)
    ang = math.degrees(math.atan(kk))
    if (abs(cc) < 0.12 and abs(ang) > 8.0) or abs(ang) > corner_angle_deg:
        return float(cc), ang, float(xi.min()), True
    # far end: walk outward from the nearest inlier while the gaps between inliers stay small
    # (a ragged edge leaves short gaps; the end of the stand leaves the line for good)
    xs = np.sort(xi)
    gaps = np.flatnonzero(np.diff(xs) > 0.25 + 0.1 * xs[:-1])
    far = float(xs[gaps[0]] if gaps.size else xs[-1])
    return float(cc), ang, far, False


def fit_edge(mask: np.ndarray, camera: CameraModel, max_angle_deg: float = 60.0,
             inlier_m: float = 0.04, min_points: int = 8):
    """The cut/uncut edge: a ground line through the feet of the crop's left boundary.

    Per image row below the horizon, the leftmost crop pixel (not on the left image border)
    is the foot of the crop's left face; its ground points are fitted with a deterministic
    RANSAC line (angle within ``max_angle_deg`` of the heading) and refined by least squares.

    Returns
    -------
    (offset_m, angle_deg, far_m, is_corner) or None
        Lateral offset at the camera foot (+ left), angle (+ CCW), forward distance of the
        farthest inlier of the run that starts nearest the camera (metres); ``is_corner``
        when the silhouette is the vertical corner of a crop block ending in front (then
        ``far_m`` is the distance of that corner and offset/angle describe its ground ray).
    """
    stages._check_mask(mask)
    if (camera.width, camera.height) != (mask.shape[1], mask.shape[0]):
        camera = camera.scaled(mask.shape[1], mask.shape[0])
    return _fit_edge_rows(mask, camera, np.arange(mask.shape[0], dtype=float),
                          np.arange(mask.shape[1], dtype=float), max_angle_deg, inlier_m, min_points)


@lru_cache(maxsize=16)
def _ground_table(camera: CameraModel, h: int, w: int) -> tuple[np.ndarray, np.ndarray]:
    # ground point (forward, left of the camera foot, metres) of every working pixel's
    # footprint centre in the input image; NaN above the horizon
    row_c, col_c = _footprint_centre(h, camera.height), _footprint_centre(w, camera.width)
    rr, cc = np.meshgrid(row_c, col_c, indexing="ij")
    with np.errstate(invalid="ignore", divide="ignore"):
        dx, dy = _ground_distance(camera, rr.ravel(), cc.ravel())
    dx = np.asarray(dx, np.float64).reshape(h, w)
    dy = np.asarray(dy, np.float64).reshape(h, w)
    dx.setflags(write=False)
    dy.setflags(write=False)
    return dx, dy


def _fit_edge_table(left, row_ok, table, max_angle_deg, inlier_m, min_points):
    # `_fit_edge_rows` + `_fit_edge_points` with the ground table: the selection, ground
    # points and RANSAC compiled (`_kernels.edge_ransac`), the least-squares refinements with
    # numpy's dot products on the compiled centring (the same numbers, bit for bit)
    h = left.size
    dx, dy, thr = np.empty(h), np.empty(h), np.empty(h)
    sel, sel2 = np.empty(h, np.bool_), np.empty(h, np.bool_)
    n = _kernels.edge_ransac(left, row_ok, table[0], table[1], _all_hypothesis_pairs(),
                             math.tan(math.radians(max_angle_deg)), float(inlier_m), int(min_points),
                             dx, dy, thr, sel)
    if n == 0:
        return None
    xi, xc, yc, st = np.empty(n), np.empty(n), np.empty(n), np.empty(5)
    for _ in range(2):
        ni = _kernels.edge_centred(dx, dy, sel, n, xi, xc, yc, st, False)
        if st[3] - st[2] < 0.1:
            return None
        kk, cc = _line_lsq_centred(xc[:ni], yc[:ni], st[0], st[1])
        if _kernels.edge_reselect(dx, dy, thr, n, kk, cc, math.sqrt(1 + kk * kk), sel2) < min_points:
            break
        sel, sel2 = sel2, sel
    ni = _kernels.edge_centred(dx, dy, sel, n, xi, xc, yc, st, True)
    if st[3] - st[2] < 0.1:
        return None
    kk, cc = _line_lsq_centred(xc[:ni], yc[:ni], st[0], st[1])
    ang = math.degrees(math.atan(kk))
    if (abs(cc) < 0.12 and abs(ang) > 8.0) or abs(ang) > 35.0:
        return cc, ang, float(st[2]), True
    return cc, ang, float(st[4]), False


def _edge_open_px(cols: int) -> int:
    # width of the horizontal opening before the left feet (odd, >= 3)
    return max(3, int(round(cols / 64)) | 1)


def _fit_edge_rows(mask, camera, row_in, col_in, max_angle_deg=60.0, inlier_m=0.04, min_points=8,
                   table=None, left=None):
    # mask: (h, w) at any resolution; row_in/col_in map its pixels to input-image coordinates.
    # A horizontal opening drops lone stalks standing out of a ragged edge: the edge is where
    # the stand becomes solid. ``left``: the leftmost pixel of each row of that opened mask,
    # -1 for none, when already known (`_kernels.mask_scan`).
    if left is None:
        k = _edge_open_px(mask.shape[1])
        mask = cv2.morphologyEx(mask, cv2.MORPH_OPEN, cv2.getStructuringElement(cv2.MORPH_RECT, (k, 1)))
        left = np.argmax(mask, axis=1)
        has = mask[np.arange(mask.shape[0]), left] > 0
    else:
        has = left >= 0
        if table is not None:
            return _fit_edge_table(left, _rows_below_horizon(camera, row_in.tobytes()), table,
                                   max_angle_deg, inlier_m, min_points)
    hz = camera.horizon_row()
    r_idx = np.flatnonzero(has & (left > 0) & (row_in > hz + 2))
    if r_idx.size < min_points:
        return None
    if r_idx.size > 160:
        r_idx = r_idx[:: int(math.ceil(r_idx.size / 160))]
    if table is not None:
        dx, dy = table[0][r_idx, left[r_idx]], table[1][r_idx, left[r_idx]]
    else:
        dx, dy = _ground_distance(camera, row_in[r_idx], col_in[left[r_idx]])
    ok = np.isfinite(dx) & (dx > 0) & (dx < 30)
    dx, dy = dx[ok], dy[ok]
    fit = _fit_edge_points(dx, dy, max_angle_deg, inlier_m, min_points)
    if fit is None or fit[3]:
        return fit
    return fit


def observe(image_bgr: np.ndarray, camera: CameraModel, profile: Profile | None = None,
            debug: DebugHook | None = None) -> CropObservation:
    """Observe the standing crop in one BGR frame (pure; the input is not modified).

    Parameters
    ----------
    image_bgr : ndarray, (rows, cols, 3) uint8
        The frame, OpenCV BGR order.
    camera : CameraModel
        The camera that took it (scaled to the image size when its size differs).
    profile : Profile, optional
        Vision parameters; the embedded default when None.
    debug : callable(name, image), optional
        Receives each stage's intermediate image (names in `STAGE_NAMES`).

    Returns
    -------
    CropObservation
    """
    prof = profile or _default_profile()
    mask, region, cam, thr = _segment(image_bgr, camera, prof, debug)
    return _measure(mask, region, cam, prof, thr)


def observation_from_mask(mask: np.ndarray, camera: CameraModel, profile: Profile | None = None,
                          soil_threshold: float = float("nan")) -> CropObservation:
    """Measurements (fraction, centroid, extents, distance, edge, end of field) of a crop mask."""
    stages._check_mask(mask)
    rows, cols = mask.shape
    if (camera.width, camera.height) != (cols, rows):
        camera = camera.scaled(cols, rows)
    return _measure(mask, mask, camera, profile or load_profile(None), soil_threshold)


@lru_cache(maxsize=64)
def _copied_rows(n_work: int, n_in: int) -> tuple[np.ndarray, np.ndarray]:
    # first and last input row that `stages.work_to_input` copies from each working row
    idx = stages.source_index(n_work, n_in)
    k = np.arange(n_work)
    first = np.searchsorted(idx, k, "left").astype(np.int16)
    last = (np.searchsorted(idx, k, "right") - 1).astype(np.int16)
    first.setflags(write=False)
    last.setflags(write=False)
    return first, last


@lru_cache(maxsize=64)
def _footprint_centre(n_work: int, n_in: int) -> np.ndarray:
    # centre (input coordinates) of each working pixel's footprint in the upscaled mask
    idx = stages.source_index(n_work, n_in)
    k = np.arange(n_work)
    out = (np.searchsorted(idx, k, "left") + np.searchsorted(idx, k, "right") - 1) / 2.0
    out.setflags(write=False)
    return out


@lru_cache(maxsize=32)
def _measure_plan(camera: CameraModel, h: int, w: int, rows: int, cols: int, g):
    # everything `_measure` needs that depends only on the camera, the sizes and the geometry
    # parameters: copy maps, footprint centres, the straight-ahead band, the ground table
    ci = stages.source_index(w, cols)
    row_c, col_c = _footprint_centre(h, rows), _footprint_centre(w, cols)
    first_in, last_in = _copied_rows(h, rows)
    ahead = _ahead_column(camera)
    bw = max(1, int(round(g.centre_band_fraction * cols / 2)))
    c0, c1 = max(0, int(round(ahead)) - bw), min(cols, int(round(ahead)) + bw + 1)
    row_ok = _rows_below_horizon(camera, row_c.tobytes())
    return ci, row_c, col_c, first_in, last_in, ahead, c0, c1, row_ok, _ground_table(camera, h, w)


def _measure(mask, region, camera, prof, thr) -> CropObservation:
    """Measure on the working-resolution ``region``; ``mask`` must be its nearest-neighbour
    upscale (`stages.work_to_input`), or ``region`` itself."""
    g = prof.geometry
    rows, cols = mask.shape
    h, w = region.shape
    ci, row_c, col_c, first_in, last_in, ahead, c0, c1, row_ok, table = _measure_plan(camera, h, w, rows, cols, g)
    # one compiled call over the working region: column extents, counts and sums, the left
    # feet of the edge fit (the same numbers as column_extents, countNonZero, reduce), the
    # extents of the upscaled mask and the medians of the straight-ahead columns
    top_w, bot_w, left = np.empty(w, np.int16), np.empty(w, np.int16), np.empty(h, np.int64)
    colsum, top, bot, sums = np.empty(w), np.empty(cols, np.int16), np.empty(cols, np.int16), np.empty(2, np.int64)
    # (a user's mask may be a strided view: the kernel reads rows as 8-byte words)
    n_have, med_h, med_b = _kernels.measure_scan(np.ascontiguousarray(region), _edge_open_px(w) // 2, ci, first_in, last_in, c0, c1,
                                                 top_w, bot_w, left, colsum, top, bot, sums)
    n_region, tot = int(sums[0]), float(sums[1])
    f = cols // w
    if f in (2, 4) and (rows, cols) == (h * f, w * f):
        # an exact 2x / 4x nearest upscale copies every working pixel f*f times
        # (see stages.work_to_input): count on the 4x / 16x smaller image
        count = n_region * f * f
    elif region is mask:
        count = n_region
    else:
        count = cv2.countNonZero(mask)
    frac = count / float(mask.size)
    seen = count > 0 and frac >= g.min_crop_fraction
    centroid, steer = None, 0.0
    if count > 0 and tot > 0:
        cx = float(np.dot(colsum, col_c) / tot)
        half = (cols - 1) / 2.0
        centroid = min(1.0, max(-1.0, (cx - half) / half))
        if seen:
            steer = centroid
    app_h = dist = None
    if seen and n_have:
        # medians of the straight-ahead columns' crop height and foot row (np.median's values)
        app_h = float(med_h)
        dist = _ahead_distance(camera, float(med_b), ahead)
    eoff = eang = efar = None
    if seen:
        edge = _fit_edge_table(left, row_ok, table, 60.0, 0.04, 8)
        if edge is not None:
            eoff, eang, efar, corner = edge
            if corner:
                eoff = eang = None
    end = False
    if seen:
        if efar is not None:
            end = efar < g.end_distance_m
        else:
            # no edge in view: the stand beside the vehicle has ended when the nearest crop
            # on the right (the crop side) stands beyond the gap
            near = _nearest_crop_right(camera, bot, ahead, bot_w[ci], _bottom_distance_table(camera, h, rows))
            end = near is None or near > g.no_edge_end_m
    return CropObservation(
        mask=mask, crop_fraction=float(frac), crop_seen=bool(seen), centroid_x=centroid,
        steering_error=float(steer), top_rows=top, bottom_rows=bot, apparent_height_px=app_h,
        crop_distance_m=dist, edge_offset_m=eoff, edge_angle_deg=eang, edge_end_m=efar,
        end_of_field=bool(end), soil_threshold=float(thr))


@lru_cache(maxsize=8)
def _bottom_distance_table(camera: CameraModel, h: int, rows: int) -> np.ndarray:
    # ground distance (m) of the last input row copied from each of the h working rows (the
    # bottom rows an upscaled mask can have), in every input column; NaN above the horizon
    last = np.searchsorted(stages.source_index(h, rows), np.arange(h), "right") - 1
    rr, cc = np.meshgrid(last.astype(float), np.arange(camera.width, dtype=float), indexing="ij")
    with np.errstate(invalid="ignore", divide="ignore"):
        dx, dy = _ground_distance(camera, rr.ravel(), cc.ravel())
        d = np.hypot(dx, dy).reshape(h, camera.width)
    d.setflags(write=False)
    return d


def _nearest_crop_right(camera: CameraModel, bottom_rows: np.ndarray, ahead_col: float,
                        work_rows: np.ndarray | None = None, table: np.ndarray | None = None):
    """Ground distance (m) of the nearest crop foot right of the straight-ahead column.

    ``work_rows`` (the working row of each column's bottom) and ``table``
    (`_bottom_distance_table`) look the distances up instead of casting the rays.
    """
    cols = np.arange(bottom_rows.size)
    sel = (bottom_rows >= 0) & (cols >= ahead_col)
    if not sel.any():
        return None
    step = max(1, int(sel.sum()) // 64)
    if table is not None:
        c = cols[sel][::step]
        d = table[work_rows[c], c]
    else:
        c = cols[sel][::step].astype(float)
        dx, dy = _ground_distance(camera, bottom_rows[sel][::step].astype(float), c)
        d = np.hypot(dx, dy)
    d = d[np.isfinite(d)]
    return float(d.min()) if d.size else None


def with_profile_overrides(profile: Profile, **sections) -> Profile:
    """A copy of ``profile`` with some section fields replaced: ``colour={"plane_b": 0.4}``."""
    out = profile
    for name, vals in sections.items():
        out = replace(out, **{name: replace(getattr(out, name), **vals)})
    return out
