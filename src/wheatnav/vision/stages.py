"""Pipeline stages as pure functions: ``stage(image, params) -> array``; inputs are never mutated.

Images are OpenCV arrays: colour images (rows, cols, 3) uint8 BGR, masks (rows, cols) uint8
with values {0, 255}. HSV images use OpenCV's ``COLOR_BGR2HSV_FULL`` coding (hue 0-255 for
0-360 deg, S and V 0-255 for [0, 1]); parameters are in natural units (degrees, [0, 1]) and
converted here.
"""

from __future__ import annotations

import math
from dataclasses import replace
from functools import lru_cache

import cv2
import numpy as np

from wheatnav.camera import CameraModel
from wheatnav.vision import _kernels
from wheatnav.vision.profile import ColourParams, LineParams, RegionParams
from wheatnav.vision.shadow import weak_region_stalks

__all__ = [
    "bgr_to_work", "bgr_to_hsv", "hue_wedge_lut", "hue_wedge_mask", "exposure_scale",
    "shade_plane_mask", "soil_score", "otsu_threshold", "soil_threshold", "colour_mask",
    "vertical_lines", "line_segments", "length_limits_px", "stand_region", "work_to_input",
    "hue_in_wedge", "green_plants", "drop_green",
]


def _check_bgr(image: np.ndarray, name: str = "image_bgr", min_px: int = 1) -> None:
    if not isinstance(image, np.ndarray):
        raise ValueError(f"{name}: expected a numpy array, got {type(image).__name__}")
    if image.ndim != 3 or image.shape[2] != 3:
        raise ValueError(f"{name}: expected shape (rows, cols, 3), got {image.shape}")
    if image.dtype != np.uint8:
        raise ValueError(f"{name}: expected dtype uint8, got {image.dtype}")
    if image.shape[0] < min_px or image.shape[1] < min_px:
        raise ValueError(f"{name}: image of {image.shape[1]}x{image.shape[0]} px is too small")


def _check_mask(mask: np.ndarray, name: str = "mask") -> None:
    if not isinstance(mask, np.ndarray) or mask.ndim != 2 or mask.dtype != np.uint8:
        got = getattr(mask, "shape", type(mask).__name__), getattr(mask, "dtype", None)
        raise ValueError(f"{name}: expected a (rows, cols) uint8 mask, got {got}")


# ----------------------------------------------------------------------------- resampling
def work_size(rows: int, cols: int, work_width_px: int) -> tuple[int, int]:
    """The working image's (width, height) in pixels for a ``rows`` x ``cols`` frame wider
    than ``work_width_px``: the aspect ratio kept, at least 2 rows."""
    w = int(work_width_px)
    return w, max(2, int(round(rows * w / cols)))


def bgr_to_work(image_bgr: np.ndarray, work_width_px: int) -> np.ndarray:
    """Box-average a BGR image down to the working width (aspect kept); never upsamples.

    Halves with exact 2x2 means while the width is at least twice the target, then
    area-resamples the rest (INTER_AREA is slow for large factors; a 2x bilinear step on
    pixel centres is exactly the 2x2 mean).

    Returns
    -------
    ndarray, shape (h, w, 3), uint8
        A new array (a copy when no resampling is needed).
    """
    _check_bgr(image_bgr, min_px=2)
    rows, cols = image_bgr.shape[:2]
    if cols <= work_width_px:
        return image_bgr.copy()
    w, h = work_size(rows, cols, work_width_px)
    img = image_bgr
    while img.shape[1] >= 2 * w and img.shape[0] >= 2 * h and img.shape[1] % 2 == 0 and img.shape[0] % 2 == 0:
        # INTER_AREA at an exact factor 2 is the 2x2 mean, on OpenCV's fast integer path
        img = cv2.resize(img, (img.shape[1] // 2, img.shape[0] // 2), interpolation=cv2.INTER_AREA)
    if img.shape[:2] != (h, w):
        img = cv2.resize(img, (w, h), interpolation=cv2.INTER_AREA)
    return img


@lru_cache(maxsize=64)
def source_index(n_src: int, n_dst: int) -> np.ndarray:
    """For each of ``n_dst`` output pixels, the source pixel that `work_to_input` copies.

    Returns
    -------
    ndarray, (n_dst,) int32, nondecreasing.
    """
    idx = cv2.resize(np.arange(n_src, dtype=np.float32).reshape(1, n_src), (n_dst, 1),
                     interpolation=cv2.INTER_NEAREST).ravel().astype(np.int32)
    idx.setflags(write=False)
    return idx


def work_to_input(mask_work: np.ndarray, rows: int, cols: int) -> np.ndarray:
    """Scale a working-resolution mask back to the input size (nearest neighbour, see `source_index`)."""
    _check_mask(mask_work, "mask_work")
    if mask_work.shape == (rows, cols):
        return mask_work.copy()
    h, w = mask_work.shape
    f = cols // w
    if f in _WIDEN and (rows, cols) == (h * f, w * f):
        # Exact factor 2 or 4 (640x480, 1280x720 from 320 px): OpenCV's nearest neighbour then
        # copies source pixel x // f (1/f is exact in binary), which is each byte repeated f
        # times along the row (one multiply by 0x0101.. on a wider integer view) and each row f
        # times; ~5x faster than cv2.resize's per-pixel table, the same bytes.
        wide_t, ones = _WIDEN[f]
        wide = (mask_work.astype(wide_t) * ones).view(np.uint8)
        out = np.empty((rows, cols), np.uint8)
        out.reshape(h, f, cols)[:] = wide[:, None, :]
        return out
    return cv2.resize(mask_work, (cols, rows), interpolation=cv2.INTER_NEAREST)


_WIDEN = {2: (np.uint16, np.uint16(0x0101)), 4: (np.uint32, np.uint32(0x01010101))}


def bgr_to_hsv(image_bgr: np.ndarray) -> np.ndarray:
    """BGR -> HSV with hue on the full 0-255 code (1.41 deg per step), S and V 0-255."""
    _check_bgr(image_bgr)
    return cv2.cvtColor(image_bgr, cv2.COLOR_BGR2HSV_FULL)


# ----------------------------------------------------------------------------- colour
def hue_in_wedge(hue_deg, hue_min_deg: float, hue_max_deg: float):
    """Whether hues (degrees) lie in the wedge from phi1 counter-clockwise to phi2.

    The wedge may wrap through 0 deg (phi1 > phi2); ``0, 360`` is the whole circle.
    """
    h = np.asarray(hue_deg, dtype=np.float64)
    width = hue_max_deg - hue_min_deg
    if width < 0:
        width += 360.0
    if width >= 360.0:
        return np.ones(h.shape, dtype=bool)
    return np.mod(h - hue_min_deg, 360.0) <= width + 1e-9


@lru_cache(maxsize=64)
def _hue_lut(hue_min_deg: float, hue_max_deg: float) -> np.ndarray:
    codes = np.arange(256, dtype=np.float64) * (360.0 / 256.0)
    lut = np.where(hue_in_wedge(codes, hue_min_deg, hue_max_deg), 255, 0).astype(np.uint8)
    lut.setflags(write=False)
    return lut


def hue_wedge_lut(params: ColourParams) -> np.ndarray:
    """256-entry lookup table: full-range hue code -> 255 inside the wedge phi1..phi2, else 0."""
    return _hue_lut(float(params.hue_min_deg), float(params.hue_max_deg))


def hue_wedge_mask(hsv: np.ndarray, params: ColourParams) -> np.ndarray:
    """Cut planes 1 and 2 (paper eqs. 1, 2, 4): pixels whose hue is inside the wedge.

    Parameters
    ----------
    hsv : ndarray, (rows, cols, 3) uint8, ``COLOR_BGR2HSV_FULL`` coding.

    Returns
    -------
    ndarray, (rows, cols) uint8, 255 inside the wedge.
    """
    _check_bgr(hsv, "hsv")
    return cv2.LUT(cv2.extractChannel(hsv, 0), hue_wedge_lut(params))


def exposure_scale(v: np.ndarray, params: ColourParams) -> float:
    """Exposure normalisation factor for V: V is divided by it so that the frame's
    ``exposure_percentile`` of V lands on ``exposure_target``; within [0.25, 4].

    Parameters
    ----------
    v : ndarray, (rows, cols) uint8
        The V channel (0-255).

    Returns
    -------
    float
        1.0 when normalisation is off; never below 0.25 (a black frame is not stretched
        into noise) nor above 4.
    """
    if params.exposure_percentile <= 0:
        return 1.0
    sub = np.ascontiguousarray(v[::2, ::2]) if v.size > 4096 else v
    hist = cv2.calcHist([sub], [0], None, [256], [0, 256]).ravel()
    cdf = np.cumsum(hist)
    k = int(np.searchsorted(cdf, cdf[-1] * params.exposure_percentile / 100.0))
    return max(0.25, min(4.0, (k + 0.5) / 255.0 / params.exposure_target))


def _plane(s: np.ndarray, v: np.ndarray, params: ColourParams, v_scale: float) -> np.ndarray:
    a, b = float(params.plane_a), float(params.plane_b)
    # 8-bit affine map centred on the plane: 128 + (a*S8 + V8/vs - 255 b), saturating, so one
    # addWeighted and one threshold evaluate the plane for every pixel.
    d = cv2.addWeighted(s, a, v, 1.0 / v_scale, 128.0 - 255.0 * b)
    if params.plane_side == "above":
        return cv2.threshold(d, 127, 255, cv2.THRESH_BINARY)[1]
    return cv2.threshold(d, 128, 255, cv2.THRESH_BINARY_INV)[1]


def shade_plane_mask(hsv: np.ndarray, params: ColourParams, v_scale: float = 1.0) -> np.ndarray:
    """Cut plane 3 (paper eq. 3): the side of ``a*S + V/v_scale = b`` that is kept.

    Parameters
    ----------
    v_scale : float
        Exposure normalisation (V is divided by it), see `exposure_scale`.

    Returns
    -------
    ndarray, (rows, cols) uint8, 255 on the kept side (points on the plane count as kept,
    to within one 8-bit step).
    """
    _check_bgr(hsv, "hsv")
    return _plane(cv2.extractChannel(hsv, 1), cv2.extractChannel(hsv, 2), params, v_scale)


def score_range(params: ColourParams) -> tuple[float, float]:
    """Lowest and highest crop-versus-soil score over S, V in [0, 1]."""
    ws, wv = float(params.score_weight_s), float(params.score_weight_v)
    lo = min(0.0, ws) + min(0.0, wv)
    hi = max(0.0, ws) + max(0.0, wv)
    return lo, (hi if hi > lo else lo + 1.0)


def _score(s: np.ndarray, v: np.ndarray, params: ColourParams, v_scale: float) -> np.ndarray:
    lo, hi = score_range(params)
    k = 1.0 / (hi - lo)
    return cv2.addWeighted(s, params.score_weight_s * k, v, params.score_weight_v * k / v_scale, -255.0 * lo * k)


def soil_score(hsv: np.ndarray, params: ColourParams, v_scale: float = 1.0) -> np.ndarray:
    """Crop-versus-soil score ``ws*S + wv*V/v_scale`` as 8-bit code ``255*(score-lo)/(hi-lo)``
    (see `score_range`)."""
    _check_bgr(hsv, "hsv")
    return _score(cv2.extractChannel(hsv, 1), cv2.extractChannel(hsv, 2), params, v_scale)


# share of the upper hue class in the wedge's last 3 deg above which it counts as a cut-off tail
_EDGE_SHARE = 0.7
_ARANGE256 = np.arange(256, dtype=np.float64)


def otsu_threshold(hist: np.ndarray) -> tuple[int, float]:
    """Otsu's threshold of a 256-bin histogram.

    Returns
    -------
    (code, separability) : (int, float)
        Pixels with code > ``code`` are the upper class; separability is the between-class
        variance over the total variance, in [0, 1] (near 0 for one-peaked histograms).
    """
    h = np.asarray(hist, dtype=np.float64).ravel()
    n = h.sum()
    if n <= 0:
        return 127, 0.0
    x = _ARANGE256 if h.size == 256 else np.arange(h.size, dtype=np.float64)
    w0 = np.cumsum(h)
    mu = np.cumsum(h * x)
    mu_t = mu[-1] / n
    var_t = float(np.dot(h, x * x)) / n - mu_t * mu_t
    w1 = n - w0
    den = w0 * w1
    # between-class variance, zero where a class is empty
    sb = np.square(mu_t * w0 - mu)
    np.divide(sb, den, out=sb, where=den > 0)
    sb[den <= 0] = 0.0
    k = int(np.argmax(sb))
    sbk = float(sb[k])
    return k, (sbk / var_t if var_t > 1e-12 else 0.0)


def otsu_thresholds(hists: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """`otsu_threshold` of every row of a (m, 256) stack of histograms in one pass.

    Bit-identical to calling `otsu_threshold` per row: histogram counts are integers, so the
    sums, cumulative sums and dot products are exact in float64 whatever their order, and the
    rest is the same element-wise arithmetic.

    Returns
    -------
    codes : ndarray, (m,) int64
    separabilities : ndarray, (m,) float64
    """
    h = np.ascontiguousarray(hists, dtype=np.float64)
    if h.ndim != 2 or h.shape[1] != 256:
        raise ValueError(f"hists: expected shape (m, 256), got {h.shape}")
    codes = np.empty(h.shape[0], np.int64)
    seps = np.empty(h.shape[0], np.float64)
    # compiled: the numpy form of the same arithmetic costs ~25 us of call overhead per stack
    _kernels.otsu_rows(h, codes, seps)
    return codes, seps


def soil_threshold(score: np.ndarray, candidate: np.ndarray, params: ColourParams) -> float:
    """Per-frame crop-versus-soil threshold (score units) from the candidates' score histogram.

    Otsu's threshold when adaptation is on and the histogram has two separable classes,
    clamped to ``soil_threshold +- adaptive_range`` and blended with ``soil_threshold`` by
    how separable they are (between ``min_separability`` and ``full_separability``);
    otherwise ``soil_threshold``.
    """
    if not params.adaptive or params.adaptive_range <= 0:
        return float(params.soil_threshold)
    if score.size > 4096:
        score = np.ascontiguousarray(score[::2, ::2])
        candidate = np.ascontiguousarray(candidate[::2, ::2])
    return threshold_from_hist(cv2.calcHist([score], [0], candidate, [256], [0, 256]), params)


def threshold_from_hist(hist: np.ndarray, params: ColourParams) -> float:
    """`soil_threshold` from the candidates' 256-bin score histogram."""
    t0 = float(params.soil_threshold)
    if not params.adaptive or params.adaptive_range <= 0:
        return t0
    hist = np.asarray(hist, dtype=np.float64).ravel()
    total = hist.sum()
    if total < 64:
        return t0
    code, sep = otsu_threshold(hist)
    return _threshold_from_otsu(total, code, sep, params)


def _threshold_from_otsu(total: float, code: int, sep: float, params: ColourParams) -> float:
    # the decision of `threshold_from_hist` once Otsu's split of the histogram is known
    t0 = float(params.soil_threshold)
    if not params.adaptive or params.adaptive_range <= 0 or total < 64:
        return t0
    # one Gaussian mode already scores 2/pi = 0.64: trust Otsu gradually, from not at all at
    # min_separability to fully at full_separability (two clearly separated classes)
    if sep < params.min_separability:
        return t0
    span = params.full_separability - params.min_separability
    w = 1.0 if span <= 0 else min(1.0, (sep - params.min_separability) / span)
    lo, hi = score_range(params)
    t = lo + (code + 0.5) / 255.0 * (hi - lo)
    t = min(max(t, t0 - params.adaptive_range), t0 + params.adaptive_range)
    return float(t0 + w * (t - t0))


def vertical_texture(gray: np.ndarray, params: ColourParams) -> np.ndarray:
    """Pixels inside a vertical (stalk-like) texture, 255; from a single 8-bit channel.

    Mean |d/dx| over a ``texture_length_px``-tall window exceeds ``texture_ratio`` times
    mean |d/dy| plus ``texture_min`` (8-bit gradient units).
    """
    _check_mask(gray, "gray")
    gx = cv2.convertScaleAbs(cv2.Sobel(gray, cv2.CV_16S, 1, 0, ksize=3))
    gy = cv2.convertScaleAbs(cv2.Sobel(gray, cv2.CV_16S, 0, 1, ksize=3))
    k = (3, max(3, int(params.texture_length_px) | 1))
    bx = cv2.blur(gx, k)
    by = cv2.blur(gy, k)
    ref = cv2.addWeighted(by, float(params.texture_ratio), by, 0.0, float(params.texture_min))
    return cv2.compare(bx, ref, cv2.CMP_GT)


def band_histograms(img: np.ndarray, mask: np.ndarray, edges, step: int = 1) -> np.ndarray:
    """256-bin histograms of an 8-bit image under a mask, one per horizontal band.

    Parameters
    ----------
    img, mask : ndarray, (rows, cols) uint8
    edges : sequence of int
        Band boundaries (rows), ``edges[0] = 0`` .. ``edges[-1] = rows``.
    step : int
        Every ``step``-th row and column only.

    Returns
    -------
    ndarray, (bands, 256) float32
    """
    step = int(step)
    if step > 1:
        img = np.ascontiguousarray(img[::step, ::step])
        mask = np.ascontiguousarray(mask[::step, ::step])
    return _sub_band_histograms(img, mask, edges, step)


def _sub_band_histograms(img_sub, mask_sub, edges, step):
    # Histograms of already subsampled images: subsampled row j is full row j * step, so band
    # [r0, r1) holds the rows ceil(r0 / step) .. ceil(r1 / step) - 1. One 1-D calcHist per band
    # is faster than a 2-D (value, band) histogram and counts exactly the same pixels.
    edges = [int(e) for e in edges]
    out = np.zeros((len(edges) - 1, 256), np.float32)
    for b in range(len(edges) - 1):
        a, z = -(-edges[b] // step), -(-edges[b + 1] // step)
        if z > a:
            out[b] = cv2.calcHist([img_sub[a:z]], [0], mask_sub[a:z], [256], [0, 256]).ravel()
    return out


@lru_cache(maxsize=64)
def _band_edges(rows: int, bands: int) -> tuple[int, ...]:
    # band boundaries (rows) of `bands` equal horizontal bands, each at least 8 rows
    nb = max(1, min(int(bands), rows // 8 or 1))
    return tuple(int(e) for e in np.linspace(0, rows, nb + 1).round().astype(int))


def _banded_thresholds(s, v, cand, dirs, vs):
    """Crop masks of every crop-versus-soil direction in ``dirs`` (ColourParams), each with
    one threshold per horizontal band; returns [(mask, thresholds)] in the order of ``dirs``.

    Far rows are hazier (paler) than near ones, and each band adapts to its own crop/soil
    contrast. Histograms are taken on every second row and column (the threshold needs the
    distribution, not every pixel), and all Otsu splits are done in one `otsu_thresholds`.
    """
    rows = s.shape[0]
    scores = [_score(s, v, d, vs) for d in dirs]
    edges = [_band_edges(rows, d.threshold_bands) for d in dirs]
    adaptive = [bool(d.adaptive and d.adaptive_range > 0) for d in dirs]
    stats = [None] * len(dirs)
    if any(adaptive):
        step = sample_step(*scores[0].shape)
        cand_sub = np.ascontiguousarray(cand[::step, ::step]) if step > 1 else cand
        hists = [(_sub_band_histograms(np.ascontiguousarray(sc[::step, ::step]) if step > 1 else sc,
                                       cand_sub, e, step) if ad else None)
                 for sc, e, ad in zip(scores, edges, adaptive, strict=True)]
        stack = np.concatenate([h for h in hists if h is not None]).astype(np.float64)
        codes, seps = otsu_thresholds(stack)
        totals = stack.sum(axis=1)
        i = 0
        for j, h in enumerate(hists):
            if h is not None:
                stats[j] = (totals[i : i + len(h)], codes[i : i + len(h)], seps[i : i + len(h)])
                i += len(h)
    res = []
    for d, score, e, st in zip(dirs, scores, edges, stats, strict=True):
        lo, hi = score_range(d)
        out = np.empty_like(score)
        ts = []
        for b, (r0, r1) in enumerate(zip(e[:-1], e[1:], strict=True)):
            if st is None:
                t = float(d.soil_threshold)
            else:
                t = _threshold_from_otsu(st[0][b], int(st[1][b]), st[2][b], d)
            if ts and d.band_drop_max >= 0:
                # Near rows are less hazy than far ones: their crop is no paler, so their
                # threshold should not sink far below the farther band's. A near band that
                # holds only ground (lit soil and a shadow on it) splits the ground instead.
                t = max(t, ts[-1] - d.band_drop_max)
            ts.append(t)
            code = (t - lo) / (hi - lo) * 255.0
            # integer score codes above the threshold code
            out[r0:r1] = cv2.threshold(score[r0:r1], math.floor(code), 255, cv2.THRESH_BINARY)[1]
        res.append((out, ts))
    return res


def green_chromaticity(bgr_mean) -> float:
    """Green chromaticity ``g / (r + g)`` of a BGR colour (e.g. a region's mean), 0.5 for black.

    Independent of brightness and of blue (which haze and sky light change most): ripe wheat
    is red-gold (~0.42 in our renderer), unripe wheat and weeds greener (~0.46-0.48).
    """
    g, r = float(bgr_mean[1]), float(bgr_mean[2])
    return 0.5 if r + g <= 0 else g / (r + g)


def greener_hue_cut(hist: np.ndarray, params: ColourParams) -> int | None:
    """Hue code (full range, 0-255) above which crop-coloured pixels may be the greener of
    two populations (unripe wheat, weeds), or None when the hues show one population.

    ``hist`` is the 256-bin hue histogram of the crop-coloured pixels, read from
    ``hue_min_deg`` counter-clockwise (a wedge through 0 deg works). Otsu's split counts when
    its separability reaches ``greener_separability``, both classes hold at least
    ``greener_min_share`` of the pixels and their mean hues differ by at least
    ``greener_hue_gap_deg``, unless 70 % of the upper class lies in the last 3 deg of the
    wedge (a population pushed against the wedge's upper plane and cut off there).
    """
    h = np.asarray(hist, dtype=np.float64).ravel()
    lo = int(round(params.hue_min_deg * 256.0 / 360.0)) % 256
    hr = np.roll(h, -lo)
    n = hr.sum()
    if n < 64:
        return None
    k, sep = otsu_threshold(hr)
    return _greener_cut(hr, n, k, sep, lo, params)


def _greener_cut(hr, n, k, sep, lo, params, weight=1):
    # the decision of `greener_hue_cut` once Otsu's split of the rolled histogram is known;
    # ``weight`` pixels per count (a sampled histogram: the 64-pixel floor stays in pixels)
    if n * weight < 64 or sep < params.greener_separability:
        return None
    x = _ARANGE256
    n0 = hr[: k + 1].sum()
    n1 = n - n0
    share = params.greener_min_share
    if n0 <= 0 or n1 <= 0 or n0 < share * n or n1 < share * n:
        return None
    m0 = float(np.dot(hr[: k + 1], x[: k + 1]) / n0)
    m1 = float(np.dot(hr[k + 1 :], x[k + 1 :]) / n1)
    if (m1 - m0) * 360.0 / 256.0 < params.greener_hue_gap_deg:
        return None
    # An upper class piled against the wedge's upper plane is the cut-off tail of one
    # population pushed there (yellower wheat, another white balance), not a second mode.
    width = (params.hue_max_deg - params.hue_min_deg) % 360.0
    top = int(width * 256.0 / 360.0)
    edge = hr[max(k + 1, top - 2) : top + 1].sum()
    if edge > _EDGE_SHARE * n1:
        return None
    return (lo + k) % 256


@lru_cache(maxsize=256)
def _roll_index(lo: int) -> np.ndarray:
    # hue codes read from code lo counter-clockwise (np.roll(..., -lo) as an index)
    idx = (np.arange(256) + lo) % 256
    idx.setflags(write=False)
    return idx


@lru_cache(maxsize=256)
def _hue_keep_lut(lo: int, cut: int) -> np.ndarray:
    # 255 for the hue codes from lo counter-clockwise to cut (inclusive), else 0
    keep = np.zeros(256, np.uint8)
    keep[(lo + np.arange((cut - lo) % 256 + 1)) % 256] = 255
    keep.setflags(write=False)
    return keep


def drop_greener(hue: np.ndarray, bgr: np.ndarray, mask: np.ndarray, params: ColourParams,
                 step: int = 1) -> np.ndarray:
    """Remove the greener of two crop-coloured populations (unripe wheat, weeds) from a mask.

    A frame may show ripe wheat beside unripe wheat or weeds: per horizontal band
    (``greener_bands``) the hues of the mask are split in two (`greener_hue_cut`), and the
    upper-hue class is dropped when its mean colour is also greener in chromaticity
    ``g / (r + g)`` (`green_chromaticity`) by ``greener_chroma_gap`` (hue alone also splits
    ripe wheat lit from two sides, whose chromaticity hardly differs). Relative, not absolute: a renderer or camera that draws all
    the wheat yellower, or a white balance that shifts it, moves the single population and
    loses nothing.

    Parameters
    ----------
    hue : ndarray, (rows, cols) uint8, full-range hue codes.
    bgr : ndarray, (rows, cols, 3) uint8, the image of the hues.
    mask : ndarray, (rows, cols) uint8 {0, 255}
    step : int
        The hue statistics of the split (`greener_stats`) from every ``step``-th row and
        column only; the checks of a split and the cut itself see every pixel.

    Returns
    -------
    ndarray, (rows, cols) uint8 {0, 255}; ``mask`` itself when nothing is removed.
    """
    _check_mask(hue, "hue")
    _check_bgr(bgr, "bgr")
    _check_mask(mask, "mask")
    edges = _band_edges(hue.shape[0], int(params.greener_bands))
    stats = greener_stats(hue, bgr, mask, edges, step)
    check = greener_checker(hue, bgr, mask, edges, params)
    return apply_greener_cuts(hue, mask, edges, greener_cuts(stats, params, check, step), params)


def sample_step(rows: int, cols: int) -> int:
    """The sampling step of the colour stage's per-frame statistics (the score histograms
    and `greener_stats`): every 2nd row and column of images over 8192 pixels, else all."""
    return 2 if rows * cols > 8192 else 1


# a band whose wedge-coloured ground is under this share of its sampled pixels shows no soil
# population to compare with (a view into the stand, the sky): nothing is cut there
SOIL_MIN_SHARE_DEN = 20


def soil_sample_step(rows: int, cols: int) -> int:
    """Sampling step of `soil_saturation`: twice the colour statistics' `sample_step` (a
    median needs fewer samples than a threshold histogram: ~4800 at 320 x 240)."""
    return 2 * sample_step(rows, cols)


def soil_saturation(hsv: np.ndarray, colour: np.ndarray, params: ColourParams, edges, step: int = 1) -> np.ndarray:
    """Median saturation code of the soil of crop-like hue, per horizontal band.

    The soil is what the cut planes 1, 2 pass (hue inside the wedge) and the crop-versus-soil
    threshold rejected (``colour == 0``), counted on every ``step``-th row and column of the
    band (rows ``r0 + ((-r0) mod step)``, ``+ step``, ...; columns 0, ``step``, ...).

    Parameters
    ----------
    hsv : ndarray, (rows, cols, 3) uint8, ``COLOR_BGR2HSV_FULL`` coding (the working image).
    colour : ndarray, (rows, cols) uint8 {0, 255}, `colour_mask`.
    edges : sequence of int
        Band boundaries (rows), increasing, from 0 to rows.
    step : int
        Sampling step (`soil_sample_step`).

    Returns
    -------
    ndarray, (len(edges) - 1,) int64: the lower median S code (the smallest code whose
    cumulative count reaches ``(n + 1) // 2``), or -1 where the band holds fewer than
    1 / `SOIL_MIN_SHARE_DEN` of its sampled pixels as soil.
    """
    lut = hue_wedge_lut(params)
    out = np.full(len(edges) - 1, -1, np.int64)
    for b in range(len(edges) - 1):
        r0, r1 = int(edges[b]), int(edges[b + 1])
        rs = r0 + (-r0) % step
        sub = hsv[rs:r1:step, ::step]
        soil = (lut[sub[..., 0]] > 0) & (colour[rs:r1:step, ::step] == 0)
        n = int(np.count_nonzero(soil))
        if n == 0 or n * SOIL_MIN_SHARE_DEN < soil.size:
            continue
        cum = np.cumsum(np.bincount(sub[..., 1][soil], minlength=256))
        out[b] = int(np.searchsorted(cum, (n + 1) // 2))
    return out


def shaded_soil_cut(hsv: np.ndarray, colour: np.ndarray, textured: np.ndarray, params: ColourParams) -> np.ndarray:
    """Drop from the colour mask the flat pixels less saturated than the soil: cast shadows on soil.

    Darkening keeps a colour's hue and lowers its value, so the crop-versus-soil score
    (``S - V``: "deeper gold") takes soil in a cast shadow (the stand's own on the path
    beside it, the harvester's) for crop once the soil's hue is close to the wheat's
    (``soil.similarity`` 0.7 and up in the simulator). Such a pixel is still soil: no more
    saturated than the lit soil of its band (skylight in a shadow is bluer, if anything it
    lowers S) and as flat as soil (the stand's texture of lit stems and dark gaps is what a
    shadow lacks, `wheatnav.vision.shadow`). A crop-coloured pixel whose saturation is below
    its band's soil median (`soil_saturation`, bands of ``threshold_bands``) and which has no
    stalk texture (``textured == 0``, `wheatnav.vision.shadow.texture_map`) is dropped.
    Shaded wheat is a deeper gold (more saturated than the soil), lit wheat has texture: both
    stay. A band without soil of crop-like hue cuts nothing.

    Parameters
    ----------
    hsv : ndarray, (rows, cols, 3) uint8, the working image's HSV (``COLOR_BGR2HSV_FULL``).
    colour : ndarray, (rows, cols) uint8 {0, 255}, `colour_mask`.
    textured : ndarray, (rows, cols) uint8 {0, 255}, `wheatnav.vision.shadow.texture_map`.

    Returns
    -------
    ndarray, (rows, cols) uint8 {0, 255}: ``colour`` itself when nothing is dropped.
    """
    _check_bgr(hsv, "hsv")
    _check_mask(colour, "colour")
    _check_mask(textured, "textured")
    if colour.shape != hsv.shape[:2] or textured.shape != colour.shape:
        raise ValueError(f"hsv {hsv.shape}, colour {colour.shape} and textured {textured.shape} differ in shape")
    rows, cols = colour.shape
    edges = _band_edges(rows, params.threshold_bands)
    med = soil_saturation(hsv, colour, params, edges, soil_sample_step(rows, cols))
    if (med < 0).all():
        return colour
    drop = np.zeros(colour.shape, bool)
    for b in range(len(edges) - 1):
        if med[b] < 0:
            continue
        r0, r1 = edges[b], edges[b + 1]
        drop[r0:r1] = (colour[r0:r1] > 0) & (hsv[r0:r1, :, 1] < med[b]) & (textured[r0:r1] == 0)
    if not drop.any():
        return colour
    out = colour.copy()
    out[drop] = 0
    return out


def greener_stats(hue: np.ndarray, bgr: np.ndarray, mask: np.ndarray, edges, step: int = 1) -> np.ndarray:
    """Per band and hue code: count, sum of green and sum of red of the mask's pixels.

    ``step`` > 1 samples every ``step``-th row and column (from row and column 0): the
    statistics are ratios and shares (a mean colour, Otsu's split, a class's share), which a
    regular sample of a crop population keeps, at a fraction of the per-pixel work.

    Returns
    -------
    ndarray, (bands, 3, 256) int64
        ``[b, 0]`` the hue histogram of band ``b`` under the mask, ``[b, 1]`` and ``[b, 2]``
        the sums of the G and R bytes of those pixels per hue code (exact integers).
    """
    nb = len(edges) - 1
    band = np.repeat(np.arange(nb, dtype=np.intp), np.diff(np.asarray(edges)))
    step = int(step)
    if step < 1:
        raise ValueError(f"step={step!r}: must be >= 1")
    if step > 1:
        band, hue, bgr, mask = band[::step], hue[::step, ::step], bgr[::step, ::step], mask[::step, ::step]
    on = mask > 0
    # one bincount per quantity over (band, hue) pairs; the sums of bytes are exact integers
    key = (band[:, None] * 256 + hue)[on]
    px = bgr[on]
    out = np.empty((nb, 3, 256), np.int64)
    out[:, 0] = np.bincount(key, minlength=nb * 256).reshape(nb, 256)
    out[:, 1] = np.bincount(key, weights=px[:, 1], minlength=nb * 256).reshape(nb, 256)
    out[:, 2] = np.bincount(key, weights=px[:, 2], minlength=nb * 256).reshape(nb, 256)
    return out


def _class_chromaticity(n: int, sum_g: int, sum_r: int) -> float:
    # `green_chromaticity` of the mean colour of n pixels, the mean as cv2.mean forms it
    # (the integer sums times 1 / n; all zero for no pixel)
    scale = 1.0 / n if n else 0.0
    return green_chromaticity((0.0, float(sum_g) * scale, float(sum_r) * scale))


def greener_split_stats(hue: np.ndarray, bgr: np.ndarray, mask: np.ndarray, r0: int, r1: int, cut: int,
                        params: ColourParams) -> tuple[float, float]:
    """Whether a band's hue split (`greener_cuts`) separates two populations or cuts one.

    Two numbers for the split of the mask's pixels of rows ``r0:r1`` at hue code ``cut``:

    - **separation**: the difference of the classes' mean chromaticity ``g/(r+g)`` in units
      of their pooled within-class standard deviation. A mixture of two equal Gaussians has
      two modes only when their means lie more than 2 standard deviations apart; one broad
      population cut by hue (the hue and the chromaticity of a colour rise together, so its
      upper half is "greener") gives 1-1.5, a second population (unripe wheat beside ripe
      wheat) more than 2.
    - **mixing**: the mean share of lower-hue pixels among the mask's pixels in a
      ``greener_mixing_px`` square around each upper-hue pixel. Unripe wheat and weeds grow in
      patches and clumps: the greener class of a real second population lies together (~0.1),
      while one ripe population split by hue (the lit and the shaded faces of the same
      stalks) interleaves at the scale of the stalks (~0.3-0.5).

    Parameters
    ----------
    hue, mask : ndarray, (rows, cols) uint8
        Full-range hue codes and the crop-coloured mask {0, 255}.
    bgr : ndarray, (rows, cols, 3) uint8
        The image of the hues.
    r0, r1 : int
        The band's rows.
    cut : int
        Hue code of the split: codes from ``hue_min_deg`` up to ``cut`` are the lower class.

    Returns
    -------
    (separation, mixing) : (float, float)
        ``(0.0, 0.0)`` when a class is empty; separation is ``inf`` for two classes of
        uniform, different chromaticity.
    """
    classes = _split_classes(hue, mask, r0, r1, cut, params)
    if classes is None:
        return 0.0, 0.0
    return _split_separation(bgr, r0, r1, *classes), _split_mixing(*classes[:2], params)


def _split_classes(hue, mask, r0, r1, cut, params):
    # the lower and upper hue classes of the band's mask and their sizes; None if one is empty
    lo = int(round(params.hue_min_deg * 256.0 / 360.0)) % 256
    on = mask[r0:r1]
    low = cv2.bitwise_and(on, cv2.LUT(hue[r0:r1], _hue_keep_lut(lo, cut)))
    up = cv2.bitwise_xor(on, low)
    n_low, n_up = cv2.countNonZero(low), cv2.countNonZero(up)
    return None if not n_up or not n_low else (low, up, n_low, n_up)


@lru_cache(maxsize=1)
def _chroma_lut() -> np.ndarray:
    # g / (r + g) of every (G, R) byte pair, index G * 256 + R; 0.5 for black (as
    # `green_chromaticity`)
    g = np.repeat(np.arange(256, dtype=np.float64), 256)
    r = np.tile(np.arange(256, dtype=np.float64), 256)
    tot = g + r
    lut = np.divide(g, tot, out=np.full(tot.shape, 0.5), where=tot > 0)
    lut.setflags(write=False)
    return lut


def _split_separation(bgr, r0, r1, low, up, n_low, n_up):
    # chromaticity of the classes' pixels through a (G, R) table, their means and pooled SD
    key = (bgr[r0:r1, :, 1].astype(np.intp) << 8) | bgr[r0:r1, :, 2]
    lut = _chroma_lut()
    c_low = lut[key[low > 0]]
    c_up = lut[key[up > 0]]
    m_low, m_up = float(c_low.mean()), float(c_up.mean())
    var = (float(np.square(c_low - m_low).sum()) + float(np.square(c_up - m_up).sum())) / (n_low + n_up)
    gap = m_up - m_low
    sd = math.sqrt(var)
    # uniform classes (sd only rounding, < 1e-9 of the [0, 1] range): infinitely apart
    return gap / sd if sd > 1e-9 else (math.inf if gap > 0 else 0.0)


def _split_mixing(low, up, params):
    k = max(1, int(params.greener_mixing_px) | 1)
    # integer box counts of each class (exact), then the lower share at every upper pixel
    # (its own count is >= 1)
    cl = cv2.boxFilter(cv2.threshold(low, 0, 1, cv2.THRESH_BINARY)[1], cv2.CV_16U, (k, k), normalize=False)
    cu = cv2.boxFilter(cv2.threshold(up, 0, 1, cv2.THRESH_BINARY)[1], cv2.CV_16U, (k, k), normalize=False)
    sel = up > 0
    nl = cl[sel].astype(np.float64)
    return float((nl / (nl + cu[sel])).mean())


def greener_checker(hue: np.ndarray, bgr: np.ndarray, mask: np.ndarray, edges, params: ColourParams):
    """The ``check`` argument of `greener_cuts` for this frame: ``check(band, cut)`` is True
    when the split is two populations by `greener_split_stats` (separation at least
    ``greener_min_separation``, mixing at most ``greener_max_mixing``); None when both tests
    are off."""
    if params.greener_min_separation <= 0 and params.greener_max_mixing >= 1:
        return None

    def check(b, cut):
        # `greener_split_stats`, the mixing only when the separation passes (it costs more)
        classes = _split_classes(hue, mask, int(edges[b]), int(edges[b + 1]), cut, params)
        if classes is None:
            return 0.0 >= params.greener_min_separation and 0.0 <= params.greener_max_mixing
        if _split_separation(bgr, int(edges[b]), int(edges[b + 1]), *classes) < params.greener_min_separation:
            return False
        return _split_mixing(*classes[:2], params) <= params.greener_max_mixing
    return check


def greener_cuts(stats: np.ndarray, params: ColourParams, check=None, step: int = 1) -> dict[int, int]:
    """The decisions of `drop_greener` from its per-band statistics (`greener_stats`).

    ``step``: the statistics' sampling step (each count stands for ``step ** 2`` pixels).

    ``check``, ``callable(band, cut) -> bool`` (`greener_checker`), must also accept a band's
    own split (one population cut by hue is not two); None skips it. Only accepted splits
    are propagated to other bands.

    Returns
    -------
    dict band -> hue code: in band ``b`` only the hue codes from ``hue_min_deg``
    counter-clockwise up to the code (inclusive) are kept; bands not listed keep all.
    """
    lo = int(round(params.hue_min_deg * 256.0 / 360.0)) % 256
    # all bands' Otsu splits at once (hue read from the wedge's lower plane, as greener_hue_cut)
    rolled_i = stats[:, :, _roll_index(lo)]
    rolled = rolled_i.astype(np.float64)
    hists = rolled[:, 0]
    totals = hists.sum(axis=1)
    codes, seps = otsu_thresholds(hists)
    # integer running sums: a class's count and colour sums are two lookups
    cum = np.cumsum(rolled_i, axis=2)

    def split(b, cut):
        # (chromaticity of the pixels kept, of those dropped, number dropped) for a cut
        (n0, g0, r0), (n, g, r) = cum[b][:, [(cut - lo) % 256, 255]].T.tolist()
        return _class_chromaticity(n0, g0, r0), _class_chromaticity(n - n0, g - g0, r - r0), n - n0

    found = {}   # band -> (hue cut, chromaticity of its ripe class)
    cuts = {}
    for b in range(len(hists)):
        cut = _greener_cut(hists[b], totals[b], int(codes[b]), seps[b], lo, params, int(step) ** 2)
        if cut is None:
            continue
        g_low, g_high, _ = split(b, cut)
        if g_high - g_low < params.greener_chroma_gap:
            continue
        if check is None or check(b, cut):
            found[b] = (cut, g_low)
            cuts[b] = cut
    if found and params.greener_propagate:
        # A band that shows only the greener crop (a view into an unripe patch) has one
        # population of its own: judge it against the nearest band's confirmed ripe class.
        for b in range(len(hists)):
            if b in found or not totals[b]:
                continue
            near = min(found, key=lambda f: abs(f - b))
            cut, g_ref = found[near]
            _, g_high, n_high = split(b, cut)
            # only where the greener crop fills most of the band (a view into a patch), not a
            # hazy far field with a tail of hues above the cut
            if n_high >= 0.5 * totals[b] and g_high - g_ref >= params.greener_chroma_gap:
                cuts[b] = cut
    return cuts


def apply_greener_cuts(hue: np.ndarray, mask: np.ndarray, edges, cuts: dict[int, int],
                       params: ColourParams) -> np.ndarray:
    """``mask`` with the hues above each band's cut removed (`greener_cuts`); ``mask``
    itself when there is no cut."""
    if not cuts:
        return mask
    lo = int(round(params.hue_min_deg * 256.0 / 360.0)) % 256
    res = mask.copy()
    for b, cut in cuts.items():
        r0, r1 = edges[b], edges[b + 1]
        res[r0:r1] = cv2.bitwise_and(mask[r0:r1], cv2.LUT(hue[r0:r1], _hue_keep_lut(lo, cut)))
    return res


@lru_cache(maxsize=64)
def _green_lut(hue_max_deg: float, green_max_deg: float) -> np.ndarray:
    # 255 for the hue codes beyond the wedge's upper plane up to green_max_deg
    codes = np.arange(256, dtype=np.float64) * (360.0 / 256.0)
    width = (green_max_deg - hue_max_deg) % 360.0
    d = np.mod(codes - hue_max_deg, 360.0)
    lut = np.where((d > 1e-9) & (d <= width + 1e-9), 255, 0).astype(np.uint8)
    lut.setflags(write=False)
    return lut


def green_plants(hsv: np.ndarray, params: ColourParams) -> np.ndarray | None:
    """Green plant pixels: hue beyond the wedge's upper plane (``hue_max_deg``) up to
    ``green_max_deg``, on the kept side of the shade plane, after the same blur as
    `colour_mask`; None when ``green_max_deg`` is 0 (off).

    Ripe wheat is never green: unripe wheat and weeds are, and a region of ripe wheat that
    the final closing of `stand_region` extends over them (a patch's border thinning out
    among the ripe stalks, a weed at the foot of the stand) is no longer the ripe stand there
    (`drop_green`).

    Returns
    -------
    ndarray, (rows, cols) uint8 {0, 255} or None.
    """
    _check_bgr(hsv, "hsv")
    if params.green_max_deg <= 0:
        return None
    if params.blur_px >= 3:
        k = int(params.blur_px) | 1
        hsv = cv2.blur(hsv, (k, k))
    h, s, v = (cv2.extractChannel(hsv, c) for c in range(3))
    hue = cv2.LUT(h, _green_lut(float(params.hue_max_deg), float(params.green_max_deg)))
    green = cv2.bitwise_and(hue, _plane(s, v, params, exposure_scale(v, params)))
    # a plant is an area, not a pixel: sensor noise scatters single pixels of a stand past the
    # wedge's upper plane (an opening with a 3x3 square keeps areas of 3x3 pixels and more)
    return cv2.morphologyEx(green, cv2.MORPH_OPEN, _rect3())


def drop_green(region: np.ndarray, green: np.ndarray | None) -> np.ndarray:
    """``region`` without the `green_plants` pixels (``region`` itself when there are none)."""
    _check_mask(region, "region")
    if green is None:
        return region
    _check_mask(green, "green")
    if green.shape != region.shape:
        raise ValueError(f"green {green.shape} and region {region.shape} differ in shape")
    return cv2.bitwise_and(region, cv2.bitwise_not(green))


# the hue codes of OpenCV's full range (256 per turn) rotated by 43 (~60 deg): the rotated codes
# run monotonically from magenta-red (~300 deg, code 0) through golds and greens, so medians
# and percentiles of crop hues (~20-50 deg) never meet the wrap-around
_HUE_ROT = 43
_CODES_PER_DEG = 256.0 / 360.0
# a working pixel with a channel at or above this (8-bit) is taken as clipped
_CLIPPED = 250


@lru_cache(maxsize=4)
def _hue_rot_lut() -> np.ndarray:
    lut = ((np.arange(256) + _HUE_ROT) & 255).astype(np.uint8)
    lut.setflags(write=False)
    return lut


def _hist_quantile(hist: np.ndarray, q: float) -> int:
    # smallest code whose cumulative count reaches q of the total (exact, integer counts)
    c = np.cumsum(hist)
    return int(np.searchsorted(c, q * c[-1], side="left"))


def green_groups_plan(work_bgr: np.ndarray, region: np.ndarray, params: ColourParams):
    """`green_among_crop`'s inputs checked and its sizes: ``(rows, cols, group_rows, groups,
    averaged_rows)`` (`green_rows`), or None when the stage is off or the image has fewer rows
    than a group (shared by the compiled twin, `wheatnav.vision.fast.green_among_crop`)."""
    _check_bgr(work_bgr, "work_bgr")
    _check_mask(region, "region")
    if work_bgr.shape[:2] != region.shape:
        raise ValueError(f"work_bgr {work_bgr.shape[:2]} and region {region.shape} differ in shape")
    if params.crop_green_margin_deg <= 0:
        return None
    rows, cols = region.shape
    n = int(params.crop_green_group_rows)
    ng = rows // n
    if ng == 0:
        return None
    return rows, cols, n, ng, green_rows(params)


def green_rows(params: ColourParams) -> int:
    """Working rows averaged down the column by `green_among_crop`: ``crop_green_rows_px``
    made odd, less one where needed to centre the window on a group of
    ``crop_green_group_rows`` rows (``rows - group`` even), at least the group (groups of 1:
    7 rows; groups of 2: 7 -> 6 rows, ``2 i - 2 .. 2 i + 3`` for the group ``2 i, 2 i + 1``)."""
    k = max(1, int(params.crop_green_rows_px) | 1)
    g = int(params.crop_green_group_rows)
    if (k - g) % 2:
        k -= 1
    return max(g, k)


def green_sample_step(rows: int, cols: int, params: ColourParams) -> int:
    """The sampling step of `green_among_crop`'s statistics: `sample_step` with
    ``crop_green_sample`` on (every 2nd row group and column of working images over 8192
    pixels), else 1 (every group and column)."""
    return sample_step(rows, cols) if params.crop_green_sample else 1


def green_among_crop(work_bgr: np.ndarray, region: np.ndarray, params: ColourParams) -> np.ndarray | None:
    """Green plants standing among the ripe crop: pixels of ``region`` whose colour, averaged
    down the column, is greener than the ripe crop of their band allows; None when
    ``crop_green_margin_deg`` is 0 (off), the region is empty, the image has fewer than
    ``crop_green_group_rows`` rows or no hue lies above a cut.

    Where an unripe patch thins out among the ripe crop, and where weeds stand in it, single
    green plants stand between the ripe ones. At the working resolution their colour blends
    with the ripe stalks beside them in the colour stage's blur, the greener-population split
    sees no second population, and the stand's closings fill them in. Three physical facts
    separate them without touching the ripe crop:

    - plants stand upright, so their colour is averaged along the column
      (``crop_green_rows_px`` working rows, `green_rows`): sensor noise drops by the
      square root of it while a plant keeps its hue (the shadow test averages along columns
      for the same reason);
    - ripe wheat is never greener than the ripe crop around it: lighting, haze and noise
      scatter the crop's hues to both sides of the band's median, green plants only to the
      upper side, so a pixel is green only when its hue lies above the band's median by at
      least ``crop_green_margin_deg`` and by ``crop_green_spread`` times the crop's own spread
      on the lower side (median minus 16th percentile, about one standard deviation);
    - a hue is only as sure as the colour's distance from grey: the shift of the middle
      channel that the hue difference means, ``dh / 60 deg * (max - min)`` (8-bit units),
      must exceed ``crop_green_noise`` times the averaged colour's noise, estimated from the
      frame (median absolute step of G between vertical neighbours in the region, which also
      holds the stand's vertical texture: an upper bound). Dark and washed-out pixels, whose
      hue noise is large, are therefore never taken for green.

    The test is relative to the frame (per ``greener_bands`` horizontal band: far crop is
    hazier), so a camera or renderer that draws every hue higher or lower shifts the crop's
    median with the plants.

    It decides once per group of ``crop_green_group_rows`` working rows (default 1: every
    row), on the mean of `green_rows` rows centred on the group: the column means already
    average several rows, so groups of 2 share one mean and one decision at half the cost.
    Columns keep the working resolution (a plant is narrow, and a horizontal mean would blend
    it with the ripe stalks beside it: at half the resolution in both directions 0.5-0.7
    points more of the unripe pixels were kept on our evaluation sets; groups of 4 rows cost
    up to 0.007 IoU at the far rows of close views). The statistics (histograms; the noise,
    from the steps of G between each group's first row and the row below it where both lie in
    ``region``) come from the groups' columns that lie in ``region`` with all their pixels
    (with ``crop_green_sample`` from every 2nd group and column only, `green_sample_step`); the
    decision is made for each group that touches the region and holds for all of its pixels
    within ``region`` (rows below the last whole group take its decision). A window with a
    clipped channel has no sure hue (`unclipped_columns`).

    Parameters
    ----------
    work_bgr : ndarray, (rows, cols, 3) uint8
        The working image (`bgr_to_work`), unblurred.
    region : ndarray, (rows, cols) uint8 {0, 255}
        The stand (`stand_region`).

    Returns
    -------
    ndarray, (rows, cols) uint8 {0, 255} or None
        The green pixels of ``region`` (`drop_green` removes them); None when there are none
        by the histograms (`green_possible`).
    """
    plan = green_groups_plan(work_bgr, region, params)
    if plan is None:
        return None
    rows, cols, n, ng, d = plan
    # the rounded mean of rows n i - (d - n) / 2 .. n i + n - 1 + (d - n) / 2 (replicated at the
    # borders) for each group n i .. n i + n - 1
    anchor = (0, (d - n) // 2)
    box = cv2.boxFilter(work_bgr, cv2.CV_16U, (1, d), anchor=anchor, normalize=False,
                        borderType=cv2.BORDER_REPLICATE)
    avg = ((box[0:n * ng:n].astype(np.uint32) + d // 2) // d).astype(np.uint8)
    hsv = cv2.cvtColor(avg, cv2.COLOR_BGR2HSV_FULL)
    hue = cv2.LUT(cv2.extractChannel(hsv, 0), _hue_rot_lut())
    sat, val = cv2.extractChannel(hsv, 1), cv2.extractChannel(hsv, 2)
    sure = unclipped_columns(work_bgr, d, anchor[1])[0:n * ng:n] > 0
    groups = region[:n * ng].reshape(ng, n, cols)
    on = groups.min(axis=1) > 0          # the group lies in the region: statistics
    touch = groups.max(axis=1) > 0       # the group touches it: decision
    edges = _band_edges(ng, params.greener_bands)
    # the statistics from every s-th group and column (``crop_green_sample``), each sampled
    # pixel standing for s^2 (the means already average several rows: neighbouring groups
    # share most of them); the decision below still looks at every pixel
    s = green_sample_step(rows, cols, params)
    on_s = on
    if s > 1:
        on_s = np.zeros_like(on)
        on_s[::s, ::s] = on[::s, ::s]
    hists = np.stack([np.bincount(hue[edges[b]:edges[b + 1]][on_s[edges[b]:edges[b + 1]]], minlength=256)
                      for b in range(len(edges) - 1)]) * (s * s)
    # the noise: steps of G between rows n i and n i + 1 that both lie in the region (i and
    # the columns every s-th)
    first = np.arange(0, ng, s) * n
    first = first[first + 1 < rows]
    g = work_bgr[:, ::s, 1].astype(np.int16)
    both = (region[first, ::s] > 0) & (region[first + 1, ::s] > 0)
    steps = np.bincount(np.abs(g[first + 1] - g[first])[both], minlength=256)
    cuts = green_cuts(hists, steps, d, params)
    if cuts is None:
        return None
    med, step, shift_min = cuts
    if not green_possible(hists, med, step):
        return None
    decided = np.zeros((ng, cols), np.uint8)
    for b in range(len(med)):
        a, z = edges[b], edges[b + 1]
        dh = hue[a:z].astype(np.int64) - int(med[b])
        # dh / (60 deg) * (max - min), max - min = S * V / 255: the middle channel's shift
        shift = dh * sat[a:z] * val[a:z]
        green = (dh > step[b]) & (shift > shift_min) & sure[a:z] & touch[a:z]
        decided[a:z][green] = 255
    out = np.repeat(decided, n, axis=0)
    if rows > n * ng:
        out = np.vstack([out, np.repeat(decided[-1:], rows - n * ng, axis=0)])
    return between_crop(cv2.bitwise_and(out, region), region, params.crop_green_among_px)


def between_crop(green: np.ndarray, region: np.ndarray, reach_px: int) -> np.ndarray:
    """The ``green`` pixels that have ripe crop (``region`` without ``green``) within
    ``reach_px`` working pixels on both sides in their row; ``green`` itself when
    ``reach_px`` is 0.

    A plant among the crop stands between ripe stalks. A green plant at the stand's foot with
    soil beside it (a weed in front of the face) is left to the other stages: it hides the
    foot of the face behind it, so taking it out would not show the foot but move the
    leftmost crop pixels of its rows up the face, i.e. the cut/uncut edge out.
    """
    if reach_px <= 0:
        return green
    ripe = cv2.bitwise_and(region, cv2.bitwise_not(green))
    kern = np.ones((1, int(reach_px) + 1), np.uint8)
    left = cv2.dilate(ripe, kern, anchor=(int(reach_px), 0))     # max of ripe[x - reach .. x]
    right = cv2.dilate(ripe, kern, anchor=(0, 0))               # max of ripe[x .. x + reach]
    return cv2.bitwise_and(green, cv2.bitwise_and(left, right))


def unclipped_columns(work_bgr: np.ndarray, rows: int, above: int) -> np.ndarray:
    """255 where no pixel of the ``rows`` rows ``y - above .. y - above + rows - 1`` down the
    column (rows replicated at the borders) has a channel at or above `_CLIPPED`: a clipped
    channel has no sure hue (an overexposed golden canopy whose red channel saturates while its
    green still rises turns "yellower" in the picture only), and the mean of a clipped and an
    unclipped pixel is not clipped itself."""
    top = work_bgr.max(axis=2)
    if rows > 1:
        top = cv2.dilate(top, np.ones((rows, 1), np.uint8), anchor=(0, above), borderType=cv2.BORDER_REPLICATE)
    return cv2.compare(top, _CLIPPED, cv2.CMP_LT)


def green_possible(hists: np.ndarray, med: np.ndarray, step: np.ndarray) -> bool:
    """Whether any band's histogram holds a code above its cut (``code - med > step``): if
    none does, `green_among_crop` finds nothing (None)."""
    for b, hist in enumerate(hists):
        first = int(med[b]) + int(math.floor(step[b])) + 1
        if first < 256 and hist[first:].any():
            return True
    return False


def green_cuts(hists: np.ndarray, steps: np.ndarray, k: int, params: ColourParams, quantiles=None):
    """The per-band decisions of `green_among_crop` from its histograms.

    Parameters
    ----------
    hists : ndarray, (bands, 256) int
        Rotated hue codes of the region's column-averaged colour per band.
    steps : ndarray, (256,) int
        Absolute steps of G between vertical neighbours inside the region.
    k : int
        Rows averaged.
    quantiles : callable(hists (n, 256) int64, qs (m,) float) -> (n, m) int64, optional
        `_hist_quantile` of every row at every q (the fast path passes a compiled one).

    Returns
    -------
    (median, step, shift_min) or None when the region is empty
        Per band the median code (int64) and the hue step above it (codes, float64), and the
        shift bound: a pixel is green when ``hue - median > step`` and
        ``(hue - median) * S * V > shift_min``.
    """
    total = hists.sum(axis=0)
    n_all = int(total.sum())
    if n_all == 0:
        return None
    min_px = max(50, n_all // 100)
    # a band with too little crop to judge it by is judged by the frame's crop
    rows = [steps] + [h if int(h.sum()) >= min_px else total for h in hists]
    q = (quantiles or _hist_quantiles)(np.stack(rows).astype(np.int64), _GREEN_QS)
    sigma = 0.0
    if steps.sum() > 0:
        # the noise of one working pixel (median absolute step / sqrt(2), times 1.4826 for a
        # Gaussian's standard deviation), then of the k-row mean
        sigma = 1.4826 / math.sqrt(2.0) * int(q[0, 0]) / math.sqrt(k)
    # hue codes * S * V: 60 deg of hue times 255 * 255 is a shift of 255 (8-bit units)
    shift_min = params.crop_green_noise * sigma * (60.0 * _CODES_PER_DEG) * 255.0
    med = q[1:, 0].astype(np.int64)
    step = np.zeros(len(hists), np.float64)
    for b in range(len(hists)):
        spread = int(med[b]) - int(q[b + 1, 1])
        step[b] = max(params.crop_green_margin_deg * _CODES_PER_DEG, params.crop_green_spread * float(spread))
    return med, step, float(shift_min)


# the median and the 16th percentile (median - 16th percentile: one standard deviation)
_GREEN_QS = np.array([0.5, 0.16])
_GREEN_QS.setflags(write=False)


def _hist_quantiles(hists: np.ndarray, qs: np.ndarray) -> np.ndarray:
    return np.array([[_hist_quantile(h, float(q)) for q in qs] for h in hists], np.int64)


@lru_cache(maxsize=16)
def _second_params(params: ColourParams) -> ColourParams:
    a = math.radians(params.second_direction_deg)
    return replace(params, score_weight_s=math.cos(a), score_weight_v=math.sin(a),
                   soil_threshold=params.second_threshold)


def colour_mask(hsv: np.ndarray, params: ColourParams, debug=None,
                bgr: np.ndarray | None = None) -> tuple[np.ndarray, float]:
    """The three cut planes and the crop-versus-soil threshold: 255 = ripe-crop coloured.

    Returns
    -------
    mask : ndarray, (rows, cols) uint8
    threshold : float
        The threshold used, score units (see `soil_score`); the mean over the
        ``threshold_bands`` horizontal bands, each of which adapts on its own.
    """
    _check_bgr(hsv, "hsv")
    if params.blur_px >= 3:
        # averaging before the per-pixel tests: sensor noise and JPEG blocks otherwise break
        # stalk runs (hue is circular, but inside the wedge it does not wrap)
        k = int(params.blur_px) | 1
        hsv = cv2.blur(hsv, (k, k))
    # three extractChannel calls are faster than one cv2.split (same planes)
    h, s, v = (cv2.extractChannel(hsv, c) for c in range(3))
    vs = exposure_scale(v, params)
    wedge = cv2.LUT(h, hue_wedge_lut(params))
    cand = cv2.bitwise_and(wedge, _plane(s, v, params, vs))
    # a second crop-versus-soil direction, ORed: sunlit wheat is brighter than the soil,
    # shaded wheat darker; the stalk and stand stages reject what the union lets in
    dirs = (params, _second_params(params)) if params.second_direction else (params,)
    masks = _banded_thresholds(s, v, cand, dirs, vs)
    out, ts = masks[0]
    if len(masks) > 1:
        out = cv2.bitwise_or(out, masks[1][0])
    if params.texture_ratio > 0:
        # Standing stalks are a vertical texture: strong horizontal gradients that persist
        # down the column, weak vertical ones. Where the colour contrast to the soil fails
        # (haze, back light) that texture still marks the stand.
        out = cv2.bitwise_or(out, vertical_texture(v, params))
    out = cv2.bitwise_and(out, cand)
    if params.greener_hue_gap_deg > 0 and bgr is not None:
        # unripe wheat and weeds among the ripe: drop the greener population
        # (its statistics from the same sample as the score histograms)
        out = drop_greener(h, bgr, out, params, sample_step(h.shape[0], h.shape[1]))
    if params.median_px >= 3:
        # sensor noise and JPEG speckle break stalk runs and seed false ones: a median
        # keeps solid surfaces and thin (>= half-kernel) stalks, drops isolated pixels
        out = cv2.medianBlur(out, int(params.median_px) | 1)
    t = float(np.mean(ts))
    if debug is not None:
        debug("hue_wedge", wedge)
        debug("colour_candidates", cand)
        debug("colour_mask", out)
    return out, t


# ----------------------------------------------------------------------------- lines
@lru_cache(maxsize=128)
def line_kernels(length_px: int, tilt_deg: float) -> tuple[np.ndarray, ...]:
    """Structuring elements for `vertical_lines`: 1-px digital line segments of ``length_px``
    rows, tilted across -x..+x so that neighbouring tilts drift at most ~1.25 px apart."""
    drift = (length_px - 1) * math.tan(math.radians(abs(tilt_deg)))
    n = 1 if drift < 0.75 else (3 if drift < 2.5 else 5)
    out = []
    for ang in np.linspace(-abs(tilt_deg), abs(tilt_deg), n) if n > 1 else (0.0,):
        t = math.tan(math.radians(float(ang)))
        half = int(math.ceil(abs(t) * (length_px - 1) / 2.0))
        k = np.zeros((length_px, 2 * half + 1), np.uint8)
        for i in range(length_px):
            k[i, half + int(round((i - (length_px - 1) / 2.0) * t))] = 1
        k.setflags(write=False)
        out.append(k)
    return tuple(out)


def vertical_lines(binary: np.ndarray, length_px: int, tilt_deg: float) -> np.ndarray:
    """Stalk pixels: pixels on near-vertical straight runs at least ``length_px`` rows long.

    The union of openings of the mask with 1-px line segments of ``length_px`` rows tilted
    between -x and +x degrees (`line_kernels`): a stalk standing within the tilt tolerance
    survives; short runs (stubble), lying straw (near-horizontal) and random texture (whose
    pixels rarely line up for ``length_px`` rows) do not.

    Parameters
    ----------
    binary : ndarray, (rows, cols) uint8 {0, 255}
    length_px : int
        Minimum run length in rows (>= 1); an even length is rounded up to the next odd one
        (OpenCV's opening with an even kernel is not anti-extensive).
    tilt_deg : float
        Tilt tolerance +-x, degrees.

    Returns
    -------
    ndarray, (rows, cols) uint8 {0, 255}
    """
    _check_mask(binary, "binary")
    length_px = int(length_px)
    if length_px < 1:
        raise ValueError(f"length_px={length_px!r}: must be >= 1")
    if length_px == 1:
        return binary.copy()
    length_px |= 1
    out = None
    for k in line_kernels(length_px, float(tilt_deg)):
        o = cv2.morphologyEx(binary, cv2.MORPH_OPEN, k, borderType=cv2.BORDER_REPLICATE)
        out = o if out is None else cv2.bitwise_or(out, o)
    return out


def banded_vertical_lines(binary: np.ndarray, limits_px: np.ndarray, tilt_deg: float,
                          gap_px: int = 0) -> np.ndarray:
    """`vertical_lines` with a per-row minimum length (one opening per band of equal limit).

    Parameters
    ----------
    limits_px : ndarray, (rows,) int
        Minimum run length for pixels of each row.
    gap_px : int
        Breaks of up to ``2 * gap_px`` rows along a run are bridged first (0 = off).
    """
    _check_mask(binary, "binary")
    limits = np.asarray(limits_px)
    if limits.shape != (binary.shape[0],):
        raise ValueError(f"limits_px: expected shape ({binary.shape[0]},), got {limits.shape}")
    out = np.zeros_like(binary)
    rows = binary.shape[0]
    if gap_px >= 1:
        # bridge short breaks along a stalk (sensor noise, JPEG) before asking for long runs;
        # the result is cut back to the mask's own pixels below
        src = cv2.morphologyEx(binary, cv2.MORPH_CLOSE,
                               cv2.getStructuringElement(cv2.MORPH_RECT, (1, 2 * int(gap_px) + 1)))
    else:
        src = binary
    change = (np.flatnonzero(limits[1:] != limits[:-1]) + 1).tolist()
    starts, ends = [0, *change], [*change, rows]
    for r0, r1 in zip(starts, ends, strict=True):
        L = int(limits[r0])
        a, b = max(0, r0 - L), min(rows, r1 + L)
        part = vertical_lines(src[a:b], L, tilt_deg)
        out[r0:r1] = part[r0 - a : r1 - a]
    return cv2.bitwise_and(out, binary) if gap_px >= 1 else out


def line_segments(stalks: np.ndarray, min_length_px: int = 2) -> np.ndarray:
    """Line segments of a stalk mask: one per connected stalk component, top to bottom.

    Returns
    -------
    ndarray, (N, 4) float32
        ``col_top, row_top, col_bottom, row_bottom`` of each segment, pixels; a segment
        runs through the mean columns of the component's top and bottom rows.
    """
    _check_mask(stalks, "stalks")
    n, lab, stats, _ = cv2.connectedComponentsWithStats(stalks, connectivity=8)
    segs = []
    for i in range(1, n):
        x, y, w, h, _area = stats[i]
        if h < min_length_px:
            continue
        sub = lab[y : y + h, x : x + w] == i
        top = np.flatnonzero(sub[0]).mean() + x
        bot = np.flatnonzero(sub[-1]).mean() + x
        segs.append((top, y, bot, y + h - 1))
    return np.asarray(segs, dtype=np.float32).reshape(-1, 4)


@lru_cache(maxsize=32)
def _length_limits(camera: CameraModel, rows: int, cols: int, lp: LineParams) -> np.ndarray:
    scale = cols / camera.width
    base = max(1, int(round(lp.min_length_px * scale)))
    limits = np.full(rows, base, dtype=np.int32)
    if lp.min_height_m > 0:
        # Row of each work row's centre in input pixels; metric minimum at the ground point
        # seen there (the foot of a stalk standing at that row), on the optical-centre column.
        r_in = (np.arange(rows) + 0.5) / scale - 0.5
        c_in = np.full(rows, (camera.width - 1) / 2.0)
        x, y = camera.pixel_to_ground(r_in, c_in)
        d = np.hypot(x - camera.forward_m, y - camera.left_m)
        ok = np.isfinite(d)
        if ok.any():
            h_px = camera.apparent_height_px(lp.min_height_m, np.where(ok, d, 1.0))
            h_px = np.minimum(np.where(ok, h_px, 0.0), lp.max_length_px) * scale
            # One band per equal share of rows below the horizon; the band's limit is its
            # smallest (farthest) row so that no standing stalk in the band is cut.
            first = int(np.argmax(ok))
            edges = np.linspace(first, rows, lp.bands + 1).round().astype(int)
            for r0, r1 in zip(edges[:-1], edges[1:], strict=True):
                if r1 > r0:
                    limits[r0:r1] = max(base, int(math.floor(float(h_px[r0:r1].min()))))
    limits.setflags(write=False)
    return limits


def length_limits_px(camera: CameraModel, rows: int, cols: int, params: LineParams) -> np.ndarray:
    """Minimum stalk length per row of a (rows, cols) working image, in working pixels.

    ``max(min_length_px, apparent height of min_height_m at the ground distance of the row)``,
    constant in ``bands`` bands below the horizon; ``min_length_px`` at and above it.
    """
    return _length_limits(camera, int(rows), int(cols), params)


# ----------------------------------------------------------------------------- region
def stand_region(colour: np.ndarray, stalks: np.ndarray, params: RegionParams, scale: float = 1.0,
                 debug=None, limits_px: np.ndarray | None = None) -> np.ndarray:
    """The standing crop as a region: colour regions anchored by stalks, gaps closed.

    The crop-coloured mask is closed into regions (``join_*`` kernel); a region is standing
    crop when it holds at least ``min_seed_fraction`` of stalk pixels (the vertical-line
    stage's evidence): the flat-topped canopy and the dark gaps between stalks belong to
    the stand they adjoin, while stubble, straw and weeds, which carry no long stalks, drop
    out with their regions. In each column the stand is kept only at and above its lowest
    stalk pixel (widened by ``foot_width_px``): ground texture in front of a stand that the
    closing chained to it is cut off at the stand's foot. The kept regions are closed once
    more (``close_*``) and regions below ``min_area_fraction`` of the image are dropped.

    Parameters
    ----------
    colour, stalks : ndarray, (rows, cols) uint8 {0, 255}
        Output of `colour_mask` and of the vertical-line stage.
    scale : float
        Working pixels per input pixel (kernel sizes are in input pixels).
    limits_px : ndarray (rows,), optional
        The vertical-line stage's minimum stalk length per row (working pixels): the stand may
        reach ``foot_margin`` of it below its lowest stalk.
    """
    _check_mask(colour, "colour")
    _check_mask(stalks, "stalks")

    def kernel(w, h):
        kw = max(1, int(round(w * scale)) | 1)
        kh = max(1, int(round(h * scale)) | 1)
        return None if kw == 1 and kh == 1 else cv2.getStructuringElement(cv2.MORPH_RECT, (kw, kh))

    # fine texture (stubble, straw, soil speckle) is opened away first so that it cannot
    # chain the stand to the ground around it; dense crop surfaces survive the opening
    kd = kernel(params.denoise_px, params.denoise_px)
    solid = colour if kd is None else cv2.morphologyEx(colour, cv2.MORPH_OPEN, kd)
    kj = kernel(params.join_width_px, params.join_height_px)
    joined = solid if kj is None else cv2.morphologyEx(solid, cv2.MORPH_CLOSE, kj, borderType=cv2.BORDER_REPLICATE)
    joined = cv2.bitwise_or(joined, stalks)
    # Regions are labelled at half resolution (4x fewer pixels to label and count); the
    # decision is copied back and cut to the full-resolution regions.
    h2, w2 = max(1, joined.shape[0] // 2), max(1, joined.shape[1] // 2)
    small = cv2.resize(joined, (w2, h2), interpolation=cv2.INTER_NEAREST)
    seeds_small = cv2.resize(stalks, (w2, h2), interpolation=cv2.INTER_AREA)
    n, lab, stats, _ = cv2.connectedComponentsWithStats(small, connectivity=8)
    # stalk coverage per region, summed over the (sparse) stalk pixels only: the sums are
    # integers, exact in float64 in any order
    on = np.flatnonzero(seeds_small)
    seeds = np.bincount(lab.ravel()[on], weights=seeds_small.ravel()[on], minlength=n) / 255.0
    area = stats[:, cv2.CC_STAT_AREA].astype(np.float64)
    keep = (seeds >= np.maximum(1.0, params.min_seed_fraction * area)) & (area >= params.min_area_fraction * small.size)
    keep[0] = False
    lut = np.where(keep, 255, 0).astype(np.uint8)
    kept_small = np.take(lut, lab)
    if params.stalk_seed_fraction < params.min_seed_fraction:
        # a thin remnant of standing crop joined to a shadow keeps its stalks
        weak = weak_region_stalks(lab, seeds, area, seeds_small, keep, params.stalk_seed_fraction,
                                  params.min_area_fraction * small.size)
        if weak is not None:
            cv2.bitwise_or(kept_small, weak, dst=kept_small)
    # A stand rises from the ground: in each column it lies at and above its lowest stalk
    # (canopy, farther crop), never below it (that is the ground in front: stubble, straw).
    seeds_kept = cv2.bitwise_and(cv2.threshold(seeds_small, 0, 255, cv2.THRESH_BINARY)[1], kept_small)
    kh = max(1, int(round(params.foot_width_px * scale / 2)) | 1)
    if kh > 1:
        seeds_kept = cv2.dilate(seeds_kept, cv2.getStructuringElement(cv2.MORPH_RECT, (kh, 1)))
    low = h2 - 1 - np.argmax(seeds_kept[::-1], axis=0)
    has = seeds_kept[low, np.arange(w2)] > 0
    if limits_px is not None and params.foot_margin > 0:
        # the lowest stretch of a stalk may be too broken to count as a full-length run:
        # allow a share of the row's minimum stalk length below the lowest detected stalk
        lim = np.asarray(limits_px)[np.clip(2 * low, 0, len(limits_px) - 1)]
        low = low + np.floor(lim * (params.foot_margin / 2.0)).astype(np.int64)
    low = np.where(has, low, -1)
    allowed = np.arange(h2, dtype=np.int32)[:, None] <= low[None, :]
    # kept_small is this function's own array (from np.take): cut it in place
    np.multiply(kept_small, allowed, out=kept_small)
    kept = work_to_input(kept_small, joined.shape[0], joined.shape[1])
    # the half-resolution labels may bridge thin gaps: dilate the decision, cut by the regions
    kept = cv2.dilate(kept, cv2.getStructuringElement(cv2.MORPH_RECT, (3, 3)))
    region = cv2.bitwise_and(kept, joined)
    if debug is not None:
        debug("joined", joined)
    kc = kernel(params.close_width_px, params.close_height_px)
    if kc is not None:
        region = cv2.morphologyEx(region, cv2.MORPH_CLOSE, kc, borderType=cv2.BORDER_REPLICATE)
    return sparse_stalks_cut(region, stalks, params)


def sparse_stalks_cut(region: np.ndarray, stalks: np.ndarray, params: RegionParams) -> np.ndarray:
    """``region`` where at least ``min_stalk_density`` of a square around each pixel, of side
    ``density_window`` times the image width, are stalk pixels; ``region`` itself when
    ``min_stalk_density`` is 0 (off).

    A stand is stalks throughout (its regions hold 66-90 % stalk pixels on the evaluation
    set): its gaps and canopy lie among stalks. `stand_region` keeps a region as a whole when
    a quarter of it are stalks, so ground that the closing joined to a stand (a cast shadow or
    lit soil at its foot, bare soil in front of an unripe patch) is carried in by the stand's
    stalks; away from the stand that ground holds few stalks of its own (weed tufts, the
    shadow's rim). The window is a share of the image (the stalks' spacing in pixels grows
    with the resolution), not pixels.

    Parameters
    ----------
    region, stalks : ndarray, (rows, cols) uint8 {0, 255}

    Returns
    -------
    ndarray, (rows, cols) uint8 {0, 255}
    """
    _check_mask(region, "region")
    _check_mask(stalks, "stalks")
    if params.min_stalk_density <= 0:
        return region
    k = max(1, int(round(params.density_window * region.shape[1])) | 1)
    st = cv2.threshold(stalks, 0, 1, cv2.THRESH_BINARY)[1]
    # integer box counts (exact in float32), compared with the share times the box's area
    n = cv2.boxFilter(st, cv2.CV_32F, (k, k), normalize=False, borderType=cv2.BORDER_REPLICATE)
    dense = cv2.compare(n, float(params.min_stalk_density) * k * k, cv2.CMP_GE)
    # the stalks themselves (widened by a pixel) always stay: a thin remnant of crop fills
    # little of the box, but it is stalks
    cv2.bitwise_or(dense, cv2.dilate(stalks, _rect3()), dst=dense)
    return cv2.bitwise_and(region, dense)


@lru_cache(maxsize=1)
def _rect3() -> np.ndarray:
    k = cv2.getStructuringElement(cv2.MORPH_RECT, (3, 3))
    k.setflags(write=False)
    return k
