"""Fast path of the pipeline: the same outputs as the stage-by-stage reference, fewer passes.

`observe()` runs these; each function here returns exactly (bit for bit) what the reference
chain of `wheatnav.vision.stages` calls returns for the same input, which
`tests/vision/test_equivalence.py` checks. Everything that depends only on the camera, the
image shape and the profile is built once and cached.
"""

from __future__ import annotations

from functools import lru_cache

import cv2
import numpy as np

from wheatnav.vision import _kernels, shadow, stages
from wheatnav.vision.profile import ColourParams, RegionParams


@lru_cache(maxsize=1)
def _half_kernel():
    # `_kernels.half_bgr` (with its software prefetch), or the same loop without it where
    # this numba / LLVM cannot compile the prefetch intrinsic (the same output either way)
    try:
        _kernels.half_bgr(np.zeros((2, 2, 3), np.uint8), np.empty((1, 1, 3), np.uint8))
    except Exception:  # noqa: BLE001 -- any compile error: fall back to the plain loop
        return _kernels.half_bgr_plain
    return _kernels.half_bgr


def bgr_to_work(image_bgr: np.ndarray, work_width_px: int, *, checked: bool = False) -> np.ndarray:
    """`stages.bgr_to_work`: its exact 2x halvings (OpenCV's INTER_AREA at factor 2, the
    rounded 2x2 mean) compiled and prefetched, ~2x faster on a frame that is not in cache; the final
    INTER_AREA resize, where one is left, is the reference's. ``checked``: the caller has
    already checked the image (``stages._check_bgr(image_bgr, min_px=2)``)."""
    if not checked:
        stages._check_bgr(image_bgr, min_px=2)
    rows, cols = image_bgr.shape[:2]
    if cols <= work_width_px:
        return image_bgr.copy()
    w, h = stages.work_size(rows, cols, work_width_px)
    img = image_bgr
    while img.shape[1] >= 2 * w and img.shape[0] >= 2 * h and img.shape[1] % 2 == 0 and img.shape[0] % 2 == 0:
        half = np.empty((img.shape[0] // 2, img.shape[1] // 2, 3), np.uint8)
        _half_kernel()(np.ascontiguousarray(img), half)
        img = half
    if img.shape[:2] != (h, w):
        img = cv2.resize(img, (w, h), interpolation=cv2.INTER_AREA)
    return img


def work_to_input(mask_work: np.ndarray, rows: int, cols: int) -> np.ndarray:
    """`stages.work_to_input`: the exact 2x upscale in one compiled pass (each working row
    widened once into its first output row and copied to the second); the reference for any
    other size (at 4x its widened integer view is faster than the compiled byte loop)."""
    stages._check_mask(mask_work, "mask_work")
    h, w = mask_work.shape
    f = cols // w if w else 0
    if f != 2 or (rows, cols) != (h * f, w * f):
        return stages.work_to_input(mask_work, rows, cols)
    out = np.empty((rows, cols), np.uint8)
    _kernels.widen_rows(mask_work, f, out)
    return out


@lru_cache(maxsize=64)
def _line_plan(limits_key: bytes, rows: int, tilt_deg: float):
    # bands of equal minimum length and the vertical segments of each band's line kernels;
    # None where the compiled pass does not apply (runs of 255 rows and more, a length < 1)
    limits = np.frombuffer(limits_key, np.int32)
    if limits.size == 0 or limits.max() >= 255 or limits.min() < 1:
        return None
    change = (np.flatnonzero(limits[1:] != limits[:-1]) + 1).tolist()
    starts, ends = [0, *change], [*change, rows]
    r0s, r1s, cs, band_k, kern_s, segs = [], [], [], [0], [0], []
    pad_r = pad_c = 0
    for r0, r1 in zip(starts, ends, strict=True):
        L = int(limits[r0])
        if L < 1:
            raise ValueError(f"length_px={L!r}: must be >= 1")
        if L == 1:
            kernels = (np.ones((1, 1), np.uint8),)
        else:
            kernels = stages.line_kernels(L | 1, float(tilt_deg))
        c = kernels[0].shape[0] // 2
        for k in kernels:
            half = k.shape[1] // 2
            for col in range(k.shape[1]):
                on = np.flatnonzero(k[:, col])
                if on.size == 0:
                    continue
                if on[-1] - on[0] + 1 != on.size:
                    raise AssertionError("line kernel column is not one run")
                segs.append((col - half, int(on[0]) - c, int(on[-1]) - c))
            kern_s.append(len(segs))
            pad_c = max(pad_c, half)
        band_k.append(len(kern_s) - 1)
        r0s.append(r0)
        r1s.append(r1)
        cs.append(c)
        pad_r = max(pad_r, 2 * c)
    i64 = np.int64
    plan = (max(pad_r, 1), max(pad_c, 1), np.asarray(r0s, i64), np.asarray(r1s, i64), np.asarray(cs, i64),
            np.asarray(band_k, i64), np.asarray(kern_s, i64), np.asarray(segs, i64).reshape(-1, 3))
    for a in plan[2:]:
        a.setflags(write=False)
    return plan


def banded_vertical_lines(binary: np.ndarray, limits_px: np.ndarray, tilt_deg: float,
                          gap_px: int = 0) -> np.ndarray:
    """`stages.banded_vertical_lines` of a {0, 255} mask: one compiled pass instead of one
    OpenCV opening per band and tilt (the reference itself where the kernel does not apply:
    bridged gaps, or runs of 255 rows and more)."""
    limits = np.ascontiguousarray(limits_px, dtype=np.int32)
    plan = None
    if gap_px < 1 and limits.shape == (binary.shape[0],) and binary.shape[1] >= 1:
        plan = _line_plan(limits.tobytes(), binary.shape[0], float(tilt_deg))
    if plan is None:
        return stages.banded_vertical_lines(binary, limits_px, tilt_deg, gap_px)
    pad_r, pad_c, r0, r1, c, band_k, kern_s, segs = plan
    out = np.empty_like(binary)
    _kernels.line_openings(np.ascontiguousarray(binary), pad_r, pad_c, r0, r1, c, band_k, kern_s, segs, out)
    return out


_second_params = stages._second_params

_SV_GRID = (np.repeat(np.arange(256, dtype=np.uint8), 256).reshape(256, 256),
            np.tile(np.arange(256, dtype=np.uint8), 256).reshape(256, 256))


def _band_of_row(edges, rows: int) -> np.ndarray:
    out = np.searchsorted(np.asarray(edges[1:-1]), np.arange(rows), side="right").astype(np.int64)
    out.setflags(write=False)
    return out


@lru_cache(maxsize=32)
def _colour_plan(params: ColourParams, rows: int):
    # Lookup tables of the per-pixel tests indexed by S * 256 + V, made by the reference's own
    # OpenCV calls on every (S, V) pair (element-wise, so each entry is what the image gets),
    # and every direction's threshold band of each row; None where the compiled passes do not
    # apply (exposure normalisation, the texture cue, directions with different bands).
    if params.exposure_percentile > 0 or params.texture_ratio > 0 or \
            (params.second_direction and _second_params(params).threshold_bands != params.threshold_bands):
        return None
    s, v = _SV_GRID
    dirs = (params, _second_params(params)) if params.second_direction else (params,)
    plane = stages._plane(s, v, params, 1.0).ravel().copy()
    scores = np.stack([stages._score(s, v, d, 1.0).ravel() for d in dirs])
    edges = stages._band_edges(rows, params.threshold_bands)
    adaptive = np.array([bool(d.adaptive and d.adaptive_range > 0) for d in dirs])
    gedges = stages._band_edges(rows, int(params.greener_bands))
    # per direction the numbers of stages._threshold_from_otsu and the band-drop limit
    dpar = np.array([[d.soil_threshold, d.adaptive_range, d.min_separability, d.full_separability,
                      *stages.score_range(d), d.band_drop_max] for d in dirs], np.float64)
    # the numbers of stages._greener_cut and greener_cuts' chromaticity test
    lo = int(round(params.hue_min_deg * 256.0 / 360.0)) % 256
    top = int((params.hue_max_deg - params.hue_min_deg) % 360.0 * 256.0 / 360.0)
    gpar = (lo, top, float(params.greener_separability), float(params.greener_min_share),
            float(params.greener_hue_gap_deg), float(params.greener_chroma_gap), float(stages._EDGE_SHARE))
    blur_k = int(params.blur_px) | 1 if params.blur_px >= 3 else 0
    plan = (dirs, edges, len(edges) - 1, plane, scores, _band_of_row(edges, rows), adaptive,
            gedges, _band_of_row(gedges, rows), dpar, stages.hue_wedge_lut(params), blur_k,
            params.greener_hue_gap_deg > 0, gpar)
    for a in (plane, scores, adaptive, dpar):
        a.setflags(write=False)
    return plan


def colour_mask(hsv: np.ndarray, params: ColourParams, debug=None,
                bgr: np.ndarray | None = None) -> tuple[np.ndarray, float]:
    """`stages.colour_mask` in two compiled passes: the candidates' score histograms on every
    second row and column, then the mask with the greener-population statistics of the same
    sample (the reference itself for exposure normalisation, the texture cue, and directions
    with different bands)."""
    stages._check_bgr(hsv, "hsv")
    rows, cols = hsv.shape[:2]
    plan = _colour_plan(params, rows)
    if plan is None:
        return stages.colour_mask(hsv, params, debug, bgr)
    dirs, edges, nb, plane, scores, band_of_row, adaptive, gedges, gband, dpar, hue_lut, blur_k, gr, gpar = plan
    greener = gr and bgr is not None
    if greener:
        stages._check_bgr(bgr, "bgr")
        if bgr.shape != hsv.shape:
            raise ValueError(f"bgr: expected shape {hsv.shape}, got {bgr.shape}")
    if blur_k:
        hsv = cv2.blur(hsv, (blur_k, blur_k))
    ts0 = np.empty(nb, np.float64)
    out = np.empty((rows, cols), np.uint8)
    hue = np.empty((rows, cols), np.uint8)
    gstats = np.zeros((len(gedges) - 1, 3, 256), np.int64)
    # the score histograms and the greener statistics (both on every 2nd row and column of
    # larger images), the thresholds, the mask and the greener pre-test in one compiled call
    step = stages.sample_step(rows, cols)
    candidate = _kernels.colour_pass(hsv, hue_lut, plane, scores, band_of_row, step,
                                     adaptive, dpar, bgr if greener else hsv, gband, greener, gpar,
                                     out, hue, gstats, ts0)
    if candidate:
        # a band may be split: the reference's decisions (its checks look at the images)
        check = stages.greener_checker(hue, bgr, out, gedges, params)
        out = stages.apply_greener_cuts(hue, out, gedges, stages.greener_cuts(gstats, params, check, step),
                                        params)
    if params.median_px >= 3:
        out = cv2.medianBlur(out, int(params.median_px) | 1)
    if debug is not None:
        wedge = cv2.LUT(hue, hue_lut)
        debug("hue_wedge", wedge)
        s_, v_ = cv2.extractChannel(hsv, 1), cv2.extractChannel(hsv, 2)
        debug("colour_candidates", cv2.bitwise_and(wedge, stages._plane(s_, v_, params, 1.0)))
        debug("colour_mask", out)
    return out, _mean(ts0.tolist())


def _mean(values) -> float:
    # float(np.mean(values)) of a short list: numpy sums fewer than 8 values one after the
    # other from 0.0 (pairwise beyond), then divides by the count
    if len(values) >= 8:
        return float(np.mean(values))
    s = 0.0
    for v in values:
        s += v
    return s / len(values)


@lru_cache(maxsize=256)
def _rect(kw: int, kh: int) -> np.ndarray:
    k = cv2.getStructuringElement(cv2.MORPH_RECT, (kw, kh))
    k.setflags(write=False)
    return k


def _kernel_px(w: float, h: float, scale: float):
    # the rectangle of stages.stand_region's kernel(): odd sizes in working pixels, None for 1x1
    kw = max(1, int(round(w * scale)) | 1)
    kh = max(1, int(round(h * scale)) | 1)
    return None if kw == 1 and kh == 1 else _rect(kw, kh)


_NO_LIMITS = np.zeros(1, np.int32)


@lru_cache(maxsize=32)
def _region_plan(params: RegionParams, scale: float, cols: int):
    # what `stand_region` and `sparse_stalks_cut` derive from the parameters, the scale and the
    # working width: the three rectangles (None for 1x1), the foot's half width, the
    # decision's numbers and the stalk-density box with its least count
    kh = max(1, int(round(params.foot_width_px * scale / 2)) | 1)
    dk = max(1, int(round(params.density_window * cols)) | 1)
    need = _density_need(dk, float(params.min_stalk_density)) if params.min_stalk_density > 0 else 0
    return (_kernel_px(params.denoise_px, params.denoise_px, scale),
            _kernel_px(params.join_width_px, params.join_height_px, scale),
            _kernel_px(params.close_width_px, params.close_height_px, scale),
            kh // 2, float(params.min_seed_fraction), float(params.stalk_seed_fraction),
            params.foot_margin > 0, params.foot_margin / 2.0, params.min_stalk_density > 0, dk, need)


def _close(mask: np.ndarray, kernel: np.ndarray) -> np.ndarray:
    # cv2.morphologyEx(mask, MORPH_CLOSE, kernel, borderType=BORDER_REPLICATE) of a rectangle:
    # compiled (`_kernels.rect_close`) for 3 and 5 wide and high, OpenCV's for other sizes
    kh, kw = kernel.shape
    if kw in (3, 5) and kh in (3, 5) and mask.shape[1] > kw:
        out = np.empty_like(mask)
        _kernels.rect_close(mask, kw // 2, kh // 2, out)
        return out
    return cv2.morphologyEx(mask, cv2.MORPH_CLOSE, kernel, borderType=cv2.BORDER_REPLICATE)


def stand_region(colour: np.ndarray, stalks: np.ndarray, params: RegionParams, scale: float = 1.0,
                 debug=None, limits_px: np.ndarray | None = None) -> np.ndarray:
    """`stages.stand_region`: the decision after the labelling (stalk coverage per region, the
    per-column foot cut, the copy back, its dilation and cut) in two compiled calls around
    OpenCV's labelling (the reference itself for odd image sizes)."""
    stages._check_mask(colour, "colour")
    stages._check_mask(stalks, "stalks")
    rows, cols = colour.shape
    if rows % 2 or cols % 2 or rows < 2 or cols < 2 or stalks.shape != colour.shape:
        return stages.stand_region(colour, stalks, params, scale, debug, limits_px)
    kd, kj, kc, foot_half, min_seed, stalk_seed, foot_on, foot_scale, dens_on, dk, need = \
        _region_plan(params, float(scale), cols)
    solid = colour if kd is None else cv2.morphologyEx(colour, cv2.MORPH_OPEN, kd)
    h2, w2 = rows // 2, cols // 2
    small = np.empty((h2, w2), np.uint8)
    seeds_small = np.empty((h2, w2), np.uint8)
    if kj is not None and kj.shape == (3, 3):
        # the 3x3 closing (the default at the 320-px width), the OR and both halves in one pass
        joined = np.empty_like(solid)
        _kernels.close3_halves(solid, stalks, joined, small, seeds_small)
    else:
        if kj is None:
            joined = solid.copy()
        else:
            joined = _close(solid, kj)
        _kernels.region_halves(joined, stalks, small, seeds_small)
    # the labels only (the areas are counted in region_keep: 3x faster than with the stats)
    n, lab = cv2.connectedComponents(small, connectivity=8, ltype=cv2.CV_32S)
    if limits_px is not None and foot_on:
        limits = np.ascontiguousarray(limits_px, dtype=np.int64)
    else:
        limits, foot_scale = _NO_LIMITS, 0.0
    region = np.empty_like(joined)
    _kernels.region_keep(lab, n, seeds_small, min_seed, stalk_seed, params.min_area_fraction * small.size,
                         foot_half, limits, foot_scale, joined, region)
    if debug is not None:
        debug("joined", joined)
    if kc is not None:
        region = _close(region, kc)
    if not dens_on:
        return region
    if dk > 32767:
        return stages.sparse_stalks_cut(region, stalks, params)
    # `sparse_stalks_cut` (the masks are checked above, the box and its count planned)
    out = np.empty_like(region)
    _kernels.sparse_cut(region, stalks, dk, need, out)
    return out


def textured_stalks(stalks: np.ndarray, hsv: np.ndarray, min_contrast: float, window_px: int) -> np.ndarray:
    """`wheatnav.vision.shadow.textured_stalks` of the V plane of ``hsv`` in one compiled call
    (the same integer box sums and float32 comparison). Returns ``stalks`` itself when
    nothing is removed."""
    if not 0.0 <= float(min_contrast) <= 1.0:
        raise ValueError(f"min_contrast={min_contrast}: must be in [0, 1]")
    if min_contrast <= 0:
        return stalks
    if int(window_px) < 1:
        raise ValueError(f"window_px={window_px}: must be >= 1")
    if hsv.shape[:2] != stalks.shape:
        raise ValueError(f"stalks {stalks.shape} and value {hsv.shape[:2]} differ in shape")
    k = int(window_px) | 1
    if k > 127 or stalks.shape[1] >= 65536:
        # the kernel's column sums are int16, its row counts uint16
        return shadow.textured_stalks(stalks, cv2.extractChannel(hsv, 2), min_contrast, window_px)
    out = np.empty_like(stalks)
    # the horizontal box sums (<= 255 k^2) in int16 where they fit
    sums_t = np.int16 if 255 * k * k <= 32767 else np.int32
    hs, hd = np.empty((k + 1, stalks.shape[1]), sums_t), np.empty((k + 1, stalks.shape[1]), sums_t)
    removed = _kernels.textured_gate(stalks, np.ascontiguousarray(hsv), k, np.float32(min_contrast * k), out, hs, hd,
                                     _NONE, _NONE_LUT, _NONE_EDGES, 1, 1, _NONE)
    return out if removed else stalks


_NONE = np.zeros((0, 0), np.uint8)
_NONE_LUT = np.zeros(256, np.uint8)
_NONE_EDGES = np.zeros(2, np.int64)


def texture_map(hsv: np.ndarray, min_contrast: float, window_px: int) -> np.ndarray:
    """`wheatnav.vision.shadow.texture_map` of the V plane of ``hsv``: the compiled gate of
    `textured_stalks` on an all-stalk mask (the same integer box sums and float32 comparison)."""
    return _texture_and_cut(hsv, min_contrast, window_px, None, None)[0]


def texture_and_soil_cut(hsv: np.ndarray, colour: np.ndarray, params: ColourParams, min_contrast: float,
                         window_px: int) -> tuple[np.ndarray, np.ndarray]:
    """``(texture_map(hsv, ...), shaded_soil_cut(hsv, colour, that map, params))`` in one
    compiled pass over the image (the soil medians first, `_kernels.soil_saturation`)."""
    return _texture_and_cut(hsv, min_contrast, window_px, colour, params)


def _texture_and_cut(hsv, min_contrast, window_px, colour, params):
    if not 0.0 <= float(min_contrast) <= 1.0:
        raise ValueError(f"min_contrast={min_contrast}: must be in [0, 1]")
    if int(window_px) < 1:
        raise ValueError(f"window_px={window_px}: must be >= 1")
    stages._check_bgr(hsv, "hsv")
    rows, cols = hsv.shape[:2]
    k = int(window_px) | 1
    hsv = np.ascontiguousarray(hsv)
    if colour is not None:
        stages._check_mask(colour, "colour")
        if colour.shape != (rows, cols):
            raise ValueError(f"hsv {hsv.shape} and colour {colour.shape} differ in shape")
    if k > 127 or cols >= 65536:
        tex = shadow.texture_map(cv2.extractChannel(hsv, 2), min_contrast, window_px)
        return tex, (None if colour is None else stages.shaded_soil_cut(hsv, colour, tex, params))
    out = np.empty((rows, cols), np.uint8)
    sums_t = np.int16 if 255 * k * k <= 32767 else np.int32
    hs, hd = np.empty((k + 1, cols), sums_t), np.empty((k + 1, cols), sums_t)
    if colour is None:
        _kernels.textured_gate(_all_on(rows, cols), hsv, k, np.float32(min_contrast * k), out, hs, hd,
                               _NONE, _NONE_LUT, _NONE_EDGES, 1, 1, _NONE)
        return out, None
    cout = np.empty_like(colour)
    _kernels.textured_gate(_all_on(rows, cols), hsv, k, np.float32(min_contrast * k), out, hs, hd, colour,
                           stages.hue_wedge_lut(params), _edges_array(rows, params.threshold_bands),
                           stages.soil_sample_step(rows, cols), stages.SOIL_MIN_SHARE_DEN, cout)
    return out, cout


@lru_cache(maxsize=16)
def _edges_array(rows: int, bands: int) -> np.ndarray:
    a = np.asarray(stages._band_edges(rows, bands), np.int64)
    a.setflags(write=False)
    return a


@lru_cache(maxsize=8)
def _all_on(rows: int, cols: int) -> np.ndarray:
    a = np.full((rows, cols), 255, np.uint8)
    a.setflags(write=False)
    return a


def shaded_soil_cut(hsv: np.ndarray, colour: np.ndarray, textured: np.ndarray, params: ColourParams) -> np.ndarray:
    """`stages.shaded_soil_cut` with the soil medians compiled and the per-pixel test in
    OpenCV's vector loops (the same comparisons); `texture_and_soil_cut` fuses it with the
    texture map. Returns ``colour`` itself when nothing is dropped."""
    rows, cols = colour.shape
    edges = stages._band_edges(rows, params.threshold_bands)
    med = np.empty(len(edges) - 1, np.int64)
    _kernels.soil_saturation(np.ascontiguousarray(hsv), colour, stages.hue_wedge_lut(params),
                             _edges_array(rows, params.threshold_bands), stages.soil_sample_step(rows, cols),
                             stages.SOIL_MIN_SHARE_DEN, med)
    if (med < 0).all():
        return colour
    sat = cv2.extractChannel(hsv, 1)
    out = None
    for b in range(len(edges) - 1):
        if med[b] < 0:
            continue
        r0, r1 = edges[b], edges[b + 1]
        # dropped: crop-coloured, S below the soil median, no texture
        drop = cv2.compare(sat[r0:r1], float(med[b]), cv2.CMP_LT)
        cv2.bitwise_and(drop, colour[r0:r1], dst=drop)
        cv2.subtract(drop, textured[r0:r1], dst=drop)
        if cv2.countNonZero(drop):
            if out is None:
                out = colour.copy()
            cv2.subtract(out[r0:r1], drop, dst=out[r0:r1])
    return colour if out is None else out


@lru_cache(maxsize=64)
def _density_need(k: int, density: float) -> int:
    # the fewest stalk pixels of a k x k box that pass the reference's comparison (float32
    # box counts against the float share times the box's area, cv2.compare CMP_GE), found by
    # that comparison itself on every count 0 .. k^2; k^2 + 1 when none passes
    counts = np.arange(k * k + 1, dtype=np.float32).reshape(1, -1)
    ok = cv2.compare(counts, float(density) * k * k, cv2.CMP_GE).ravel()
    return int(np.argmax(ok)) if ok.any() else k * k + 1


def sparse_stalks_cut(region: np.ndarray, stalks: np.ndarray, params: RegionParams) -> np.ndarray:
    """`stages.sparse_stalks_cut` in one compiled pass (the box counts, their threshold, the
    3x3 dilation of the stalks, the OR and the AND); ``region`` itself when off."""
    stages._check_mask(region, "region")
    stages._check_mask(stalks, "stalks")
    if params.min_stalk_density <= 0:
        return region
    k = max(1, int(round(params.density_window * region.shape[1])) | 1)
    if stalks.shape != region.shape or k > 32767:
        return stages.sparse_stalks_cut(region, stalks, params)
    out = np.empty_like(region)
    _kernels.sparse_cut(region, stalks, k, _density_need(k, float(params.min_stalk_density)), out)
    return out


@lru_cache(maxsize=8)
def _mean_rcp(k: int) -> float:
    # (s + k // 2) // k as the float32 product (s + k // 2) * r truncated, r the float32 1 / k
    # rounded up a few units in the last place, checked for every sum s of k uint8 values
    # (one exists for every k `stages.green_rows` gives)
    s = np.arange(0, k * 255 + 1).astype(np.float32) + np.float32(k // 2)
    want = (np.arange(0, k * 255 + 1) + k // 2) // k
    r = np.float32(1.0 / k)
    for _ in range(64):
        if np.array_equal((s * r).astype(np.int32), want):
            return float(r)
        r = np.nextafter(r, np.float32(1.0))
    raise ValueError(f"crop_green_rows_px: no exact float32 mean over {k} rows")


def green_among_crop(work_bgr: np.ndarray, region: np.ndarray, params: ColourParams) -> np.ndarray | None:
    """`stages.green_among_crop` (the same output bit for bit) in two compiled passes and one
    cvtColor: `_kernels.green_groups` (the row groups' column means, region groups and noise
    histogram), OpenCV's HSV of the means, and `_kernels.green_decide` (histograms,
    `stages.green_cuts`, the decision with the clipping test, its copy to the group's rows)."""
    return _green_among_crop(work_bgr, region, params, False)


def drop_green_among_crop(work_bgr: np.ndarray, region: np.ndarray, params: ColourParams) -> np.ndarray:
    """``stages.drop_green(region, stages.green_among_crop(work_bgr, region, params))`` (bit for
    bit): with ``crop_green_among_px`` 0 the decision's copy to the rows writes the region
    without the green pixels itself (no green image, no bitwise_not / bitwise_and passes);
    ``region`` itself when nothing is green."""
    if params.crop_green_among_px > 0:
        return stages.drop_green(region, _green_among_crop(work_bgr, region, params, False))
    out = _green_among_crop(work_bgr, region, params, True)
    return region if out is None else out


def _green_among_crop(work_bgr, region, params, drop):
    # `green_among_crop`; with ``drop`` (only where between_crop is the identity) the region
    # without the green pixels instead
    plan = stages.green_groups_plan(work_bgr, region, params)
    if plan is None:
        return None
    rows, cols, g, ng, d = plan
    avg = np.empty((ng, cols, 3), np.uint8)
    flat = np.ascontiguousarray(work_bgr).reshape(rows, cols * 3)
    reg = np.ascontiguousarray(region)
    # groups of one row: the group lies in the region (statistics) and touches it (decision)
    # where the row does
    on, touch = (reg, reg) if g == 1 else (np.empty((ng, cols), np.uint8), np.empty((ng, cols), np.uint8))
    steps = np.zeros(256, np.int64)
    ss = stages.green_sample_step(rows, cols, params)
    _kernels.green_groups(flat, reg, g, d, _mean_rcp(d), avg.reshape(ng, cols * 3), on, touch, steps, ss)
    hsv = cv2.cvtColor(avg, cv2.COLOR_BGR2HSV_FULL)
    edges, bands = _green_bands(ng, int(params.greener_bands))
    out = np.empty_like(reg)
    if not _kernels.green_decide(hsv, on, touch, flat, stages._CLIPPED, bands, len(edges) - 1, stages._HUE_ROT, steps, d,
                                 stages._GREEN_QS, params.crop_green_margin_deg * stages._CODES_PER_DEG,
                                 float(params.crop_green_spread), float(params.crop_green_noise),
                                 60.0 * stages._CODES_PER_DEG, g, reg, out, drop, ss):
        return None
    return out if drop else stages.between_crop(out, reg, params.crop_green_among_px)


@lru_cache(maxsize=16)
def _green_bands(rows: int, bands: int):
    edges = stages._band_edges(rows, bands)
    bor = _band_of_row(edges, rows)
    bor.setflags(write=False)
    return edges, bor
