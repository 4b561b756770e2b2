"""Speed refactors must not change what vision outputs.

The fast paths are checked against the slow reference kept beside them (per-histogram Otsu,
2-D band histograms), and observe() outputs of four hand-built frames are pinned by a hash of
every `CropObservation` field (mask bytes, column extents, the exact repr of each scalar).
A deliberate change of the algorithm updates PINNED and says so in its commit.
"""

import hashlib

import cv2
import numpy as np
import pytest
from vision_scenes import stand_image

from wheatnav.camera import CameraModel
from wheatnav.vision import _kernels, fast, stages
from wheatnav.vision.observe import observe
from wheatnav.vision.profile import load_profile

# name -> (sha256 prefix of all fields, crop_fraction, edge seen, end_of_field)
PINNED = {
    "edge": ("c8e6924ee9078f9e", 0.3369, True, False),
    "end": ("b462b071ba6a8726", 0.3407, True, False),
    # green_among_crop: 4 px of the greener part at one decision per row (the default); with groups of 2
    # and sampled statistics (opt-in since session 8) none: 05830cf9fafa85b0
    "greener": ("e13ae22decf6357b", 0.3363, False, True),
    "noisy720": ("ac7ead9b3afe55fa", 0.3976, True, False),
}


def _frames():
    cam = CameraModel(width=640, height=480)
    img, _ = stand_image(cam, [(0.5, 12.0, -6.0, -0.4, 0.95)], seed=3)
    yield "edge", img, cam
    img, _ = stand_image(cam, [(0.8, 3.0, -6.0, -0.5, 0.95), (6.0, 14.0, -6.0, 1.0, 0.9)], seed=5)
    yield "end", img, cam
    img, _ = stand_image(cam, [(0.6, 12.0, -6.0, 0.3, 0.95)], seed=7)
    hsv = cv2.cvtColor(img, cv2.COLOR_BGR2HSV_FULL)
    h = hsv[..., 0].astype(np.int16)
    h[:, 400:] += 12  # the right part of the stand greener (unripe)
    hsv[..., 0] = np.clip(h, 0, 255).astype(np.uint8)
    yield "greener", cv2.cvtColor(hsv, cv2.COLOR_HSV2BGR_FULL), cam
    cam2 = CameraModel(width=1280, height=720)
    img, _ = stand_image(cam2, [(0.5, 12.0, -6.0, -0.4, 0.95)], seed=9)
    rng = np.random.default_rng(11)
    yield "noisy720", cv2.add(img, rng.integers(0, 40, img.shape, dtype=np.uint8)), cam2


def _digest(obs) -> str:
    d = hashlib.sha256()
    for k in obs.__dataclass_fields__:
        v = getattr(obs, k)
        d.update(k.encode())
        if isinstance(v, np.ndarray):
            d.update(np.ascontiguousarray(v).tobytes() + str(v.dtype).encode())
        else:
            d.update(repr(v).encode())
    return d.hexdigest()[:16]


@pytest.mark.parametrize("name,img,cam", list(_frames()), ids=lambda x: x if isinstance(x, str) else "")
def test_observe_outputs_pinned(name, img, cam):
    before = img.copy()
    obs = observe(img, cam)
    digest, frac, edge, end = PINNED[name]
    assert (round(obs.crop_fraction, 4), obs.edge_offset_m is not None, obs.end_of_field) == (frac, edge, end)
    assert _digest(obs) == digest
    assert np.array_equal(img, before)
    # the same frame twice: no state carried between calls (caches are pure)
    assert _digest(observe(img, cam)) == digest


def _random_hists(n: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    out = np.zeros((n, 256), np.float32)
    for i in range(n):
        kind = i % 5
        if kind == 0:
            out[i, rng.integers(0, 256)] = rng.integers(1, 1000)     # one bin: no split
        elif kind == 1:
            out[i] = rng.integers(0, 300, 256)
        elif kind == 2:
            out[i, rng.integers(0, 256, 4)] = rng.integers(0, 5000, 4)
        elif kind == 3:
            x = np.concatenate([rng.normal(rng.uniform(0, 255), rng.uniform(1, 30), 3000),
                                rng.normal(rng.uniform(0, 255), 10, rng.integers(1, 3000))])
            out[i] = np.bincount(np.clip(x, 0, 255).astype(int), minlength=256)
        # kind 4: empty histogram
    return out


def test_batched_otsu_is_bit_identical_to_per_histogram():
    hists = _random_hists(400)
    codes, seps = stages.otsu_thresholds(hists)
    ref = [stages.otsu_threshold(h) for h in hists]
    assert [int(c) for c in codes] == [k for k, _ in ref]
    # exact float equality, not approx: downstream thresholds must not move by one ulp
    assert [float(s) for s in seps] == [float(s) for _, s in ref]
    assert sum(s > 0.5 for _, s in ref) > 50 and sum(s == 0.0 for _, s in ref) >= 80


@pytest.mark.parametrize("rows,edges,step", [(240, (0, 120, 240), 2), (240, (0, 80, 160, 240), 1),
                                             (181, (0, 60, 121, 181), 2), (17, (0, 9, 17), 3)])
def test_band_histograms_equal_a_2d_reference(rows, edges, step):
    rng = np.random.default_rng(rows)
    img = rng.integers(0, 256, (rows, 97), dtype=np.uint8)
    mask = np.where(rng.random((rows, 97)) < 0.6, 255, 0).astype(np.uint8)
    got = stages.band_histograms(img, mask, edges, step)
    band = np.searchsorted(np.asarray(edges), np.arange(rows), side="right") - 1
    ref = np.zeros_like(got)
    for r in range(0, rows, step):
        sel = mask[r, ::step] > 0
        ref[band[r]] += np.bincount(img[r, ::step][sel], minlength=256)
    assert got.shape == (len(edges) - 1, 256) and got.dtype == np.float32
    assert np.array_equal(got, ref)
    assert got.sum() == (mask[::step, ::step] > 0).sum()


@pytest.mark.parametrize("shape,size", [((240, 320), (640, 480)), ((180, 320), (1280, 720)),
                                        ((37, 53), (106, 74)), ((37, 53), (212, 148)),
                                        ((240, 320), (800, 600)), ((240, 320), (640, 481))])
def test_work_to_input_equals_opencv_nearest(shape, size):
    rng = np.random.default_rng(shape[0])
    m = rng.integers(0, 256, shape, dtype=np.uint8)   # any bytes, not only {0, 255}
    got = stages.work_to_input(m, size[1], size[0])
    assert got.flags.c_contiguous and got.dtype == np.uint8
    assert np.array_equal(got, cv2.resize(m, size, interpolation=cv2.INTER_NEAREST))


def _random_band_limits(rng, rows, max_len):
    nb = int(rng.integers(1, 5))
    bounds = [0, *sorted(rng.integers(0, rows, nb - 1).tolist()), rows]
    lim = np.ones(rows, np.int32)
    for a, b in zip(bounds[:-1], bounds[1:], strict=True):
        lim[a:b] = int(rng.integers(1, max_len))
    return lim


def test_fast_line_openings_equal_the_opencv_reference():
    # random masks (noise, vertical runs of every length, both borders touched), random bands
    # of minimum lengths up to 254 rows (the uint8 run counters saturate at 255), several tilts
    rng = np.random.default_rng(2)
    kept = 0
    for i in range(160):
        rows, cols = int(rng.integers(4, 300)), int(rng.integers(2, 70))
        m = np.where(rng.random((rows, cols)) < rng.uniform(0.3, 0.98), 255, 0).astype(np.uint8)
        if i % 2:
            m = cv2.dilate(m, np.ones((int(rng.integers(1, 40)), 1), np.uint8))
        lim = _random_band_limits(rng, rows, 60 if i % 4 else 255)
        tilt = float(rng.choice([0.0, 2.0, 5.0, 12.0, 25.0]))
        ref = stages.banded_vertical_lines(m, lim, tilt, 0)
        got = fast.banded_vertical_lines(m, lim, tilt)
        assert np.array_equal(got, ref), (i, rows, cols, tilt)
        kept += int(np.count_nonzero(ref))
    assert kept > 10000      # the openings kept something to compare


def test_fast_line_openings_on_a_rendered_colour_mask():
    cam = CameraModel(width=640, height=480)
    img, _ = stand_image(cam, [(0.5, 12.0, -6.0, -0.4, 0.95)], seed=3)
    prof = load_profile(None)
    work = stages.bgr_to_work(img, prof.region.work_width_px)
    colour, _ = stages.colour_mask(stages.bgr_to_hsv(work), prof.colour, None, work)
    lim = stages.length_limits_px(cam, work.shape[0], work.shape[1], prof.lines)
    ref = stages.banded_vertical_lines(colour, lim, prof.lines.tilt_deg, 0)
    assert 0.05 < np.count_nonzero(ref) / ref.size < 0.6
    assert np.array_equal(fast.banded_vertical_lines(colour, lim, prof.lines.tilt_deg), ref)


def _colour_frames():
    for name, img, _cam in _frames():
        if img.shape[1] == 640:
            yield name, img
    rng = np.random.default_rng(4)
    # odd sizes (OpenCV's vector loops leave scalar tails), random colours around the wedge
    for rows, cols in ((37, 53), (61, 101), (120, 161)):
        hsv = np.stack([rng.integers(0, 60, (rows, cols)), rng.integers(0, 256, (rows, cols)),
                        rng.integers(0, 256, (rows, cols))], axis=2).astype(np.uint8)
        yield f"random{rows}", cv2.cvtColor(hsv, cv2.COLOR_HSV2BGR_FULL)


_COLOUR_VARIANTS = (
    {}, {"second_direction": False}, {"adaptive": False}, {"blur_px": 0}, {"blur_px": 5}, {"band_drop_max": -1.0},
    {"median_px": 3}, {"greener_hue_gap_deg": 0.0}, {"threshold_bands": 3, "greener_bands": 1},
    {"hue_min_deg": 350.0, "hue_max_deg": 50.0}, {"plane_side": "below", "plane_b": 1.2},
    {"greener_propagate": False},
    {"greener_min_separation": 2.0, "greener_max_mixing": 0.25},
    {"greener_min_separation": 0.5, "greener_max_mixing": 0.6, "greener_mixing_px": 3},
)


@pytest.mark.parametrize("variant", _COLOUR_VARIANTS, ids=lambda v: ",".join(v) or "default")
def test_fast_colour_mask_equals_the_reference(variant):
    from dataclasses import replace
    params = replace(load_profile(None).colour, **variant)
    n_masks = 0
    for name, img in _colour_frames():
        work = stages.bgr_to_work(img, 320)
        hsv = stages.bgr_to_hsv(work)
        ref, t_ref = stages.colour_mask(hsv, params, None, work)
        got, t_got = fast.colour_mask(hsv, params, None, work)
        assert np.array_equal(got, ref), name
        assert t_got == t_ref, name
        n_masks += int(np.count_nonzero(ref) > 0)
    assert n_masks >= 4


def test_greener_split_happens_on_the_pinned_frame():
    # the fast and the reference colour stages both drop the greener right part (not a no-op)
    params = load_profile(None).colour
    img = next(f[1] for f in _frames() if f[0] == "greener")
    work = stages.bgr_to_work(img, 320)
    hsv = cv2.blur(stages.bgr_to_hsv(work), (3, 3))
    on = np.full(hsv.shape[:2], 255, np.uint8)
    edges = stages._band_edges(hsv.shape[0], params.greener_bands)
    stats = stages.greener_stats(cv2.extractChannel(hsv, 0), work, on, edges)
    assert stages.greener_cuts(stats, params)          # at least one band is split


def test_greener_statistics_give_cv2_mean_chromaticity():
    # the chromaticity of a class from the integer sums is the one of cv2.mean's mean colour
    rng = np.random.default_rng(8)
    for _ in range(50):
        rows, cols = int(rng.integers(8, 80)), int(rng.integers(8, 80))
        bgr = rng.integers(0, 256, (rows, cols, 3), dtype=np.uint8)
        hue = rng.integers(0, 256, (rows, cols), dtype=np.uint8)
        mask = np.where(rng.random((rows, cols)) < rng.uniform(0, 1), 255, 0).astype(np.uint8)
        cut = int(rng.integers(0, 256))
        stats = stages.greener_stats(hue, bgr, mask, (0, rows))[0]
        low = cv2.bitwise_and(mask, np.where(hue <= cut, 255, 0).astype(np.uint8))
        n, g, r = (int(v) for v in stats[:, : cut + 1].sum(axis=1))
        assert n == cv2.countNonZero(low)
        assert stages._class_chromaticity(n, g, r) == stages.green_chromaticity(cv2.mean(bgr, low))


_REGION_VARIANTS = ({}, {"foot_margin": 0.5}, {"denoise_px": 3.0, "foot_width_px": 1.0},
                    {"min_seed_fraction": 0.7, "stalk_seed_fraction": 0.02},     # many weak regions
                    {"stalk_seed_fraction": 1.0},
                    {"join_width_px": 0.0, "join_height_px": 0.0, "close_width_px": 0.0,
                     "close_height_px": 0.0, "min_area_fraction": 0.0, "min_seed_fraction": 0.3},
                    {"min_stalk_density": 0.3}, {"min_stalk_density": 0.1, "density_window": 0.2},
                    # the final closing 3x3, 3x5, 5x3 (compiled) and 7x7 (OpenCV), the join 5x5
                    {"close_width_px": 6.0, "close_height_px": 6.0},
                    {"close_width_px": 6.0, "close_height_px": 10.0},
                    {"close_width_px": 10.0, "close_height_px": 6.0},
                    {"close_width_px": 14.0, "close_height_px": 14.0},
                    {"join_width_px": 10.0, "join_height_px": 10.0})


@pytest.mark.parametrize("variant", _REGION_VARIANTS, ids=lambda v: ",".join(v) or "default")
def test_fast_stand_region_equals_the_reference(variant):
    from dataclasses import replace
    prof = load_profile(None)
    rp = replace(prof.region, **variant)
    rng = np.random.default_rng(6)
    cases = []
    for _name, img, cam in _frames():
        work = stages.bgr_to_work(img, 320)
        colour, _ = stages.colour_mask(stages.bgr_to_hsv(work), prof.colour, None, work)
        lim = stages.length_limits_px(cam, work.shape[0], work.shape[1], prof.lines)
        cases.append((colour, stages.banded_vertical_lines(colour, lim, 5.0, 0), lim, work.shape[1] / img.shape[1]))
    for rows, cols in ((40, 60), (38, 94), (2, 2)):
        colour = np.where(rng.random((rows, cols)) < 0.6, 255, 0).astype(np.uint8)
        stalks = cv2.bitwise_and(colour, np.where(rng.random((rows, cols)) < 0.3, 255, 0).astype(np.uint8))
        cases.append((colour, stalks, rng.integers(1, 30, rows).astype(np.int32), 1.0))
    kept = 0
    for colour, stalks, lim, scale in cases:
        ref = stages.stand_region(colour, stalks, rp, scale, None, lim)
        assert np.array_equal(fast.stand_region(colour, stalks, rp, scale, None, lim), ref)
        kept += int(np.count_nonzero(ref))
    assert kept > 1000


@pytest.mark.parametrize("kw,kh", ((3, 3), (3, 5), (5, 3), (5, 5)))
def test_compiled_rect_closing_equals_opencv(kw, kh):
    # _kernels.rect_close: the dilation and erosion as flat max / min passes with clamped
    # rows and columns, exactly OpenCV's closing with BORDER_REPLICATE, small images included
    rng = np.random.default_rng(kw * 10 + kh)
    kern = cv2.getStructuringElement(cv2.MORPH_RECT, (kw, kh))
    changed = 0
    for rows, cols in ((240, 320), (37, 23), (1, 7), (2, 6), (4, 9), (5, kw + 1)):
        for dens in (0.3, 0.6, 0.97):
            img = np.where(rng.random((rows, cols)) < dens, 255, 0).astype(np.uint8)
            ref = cv2.morphologyEx(img, cv2.MORPH_CLOSE, kern, borderType=cv2.BORDER_REPLICATE)
            out = np.empty_like(img)
            _kernels.rect_close(img, kw // 2, kh // 2, out)
            assert np.array_equal(out, ref), (rows, cols, dens)
            changed += int(np.count_nonzero(ref != img))
    assert changed > 1000        # the closing does fill gaps


def test_mask_scan_equals_the_numpy_and_opencv_reference():
    from wheatnav.vision import _kernels
    rng = np.random.default_rng(9)
    for i in range(400):
        rows, cols = int(rng.integers(1, 30)), int(rng.integers(1, 50))
        m = np.where(rng.random((rows, cols)) < rng.uniform(0, 1), 255, 0).astype(np.uint8)
        if i % 3 == 0:
            m[:] = 255 * (rng.random((rows, 1)) < 0.5)    # whole rows: windows clipped both sides
        k = int(rng.choice([3, 5, 7, 9]))
        opened = cv2.morphologyEx(m, cv2.MORPH_OPEN, cv2.getStructuringElement(cv2.MORPH_RECT, (k, 1)))
        first = np.argmax(opened, axis=1)
        ref_left = np.where(opened[np.arange(rows), first] > 0, first, -1)
        top, bot = np.empty(cols, np.int16), np.empty(cols, np.int16)
        n, s, left = np.empty(cols, np.int64), np.empty(cols, np.int64), np.empty(rows, np.int64)
        _kernels.mask_scan(m, k // 2, top, bot, n, s, left)
        on = m > 0
        any_ = on.any(axis=0)
        ref_top = np.where(any_, np.argmax(on, axis=0), -1)
        ref_bot = np.where(any_, rows - 1 - np.argmax(on[::-1], axis=0), -1)
        assert np.array_equal(left, ref_left) and np.array_equal(top, ref_top) and np.array_equal(bot, ref_bot)
        assert np.array_equal(n, np.count_nonzero(m, axis=0))
        assert np.array_equal(s, cv2.reduce(m, 0, cv2.REDUCE_SUM, dtype=cv2.CV_32S).ravel())


def test_fast_textured_stalks_equals_the_reference():
    from wheatnav.vision.shadow import textured_stalks
    rng = np.random.default_rng(10)
    removed = kept = 0
    for i in range(300):
        rows, cols = int(rng.integers(1, 60)), int(rng.integers(1, 60))
        hsv = rng.integers(0, 256, (rows, cols, 3), dtype=np.uint8)
        if i % 2:   # vertical stripes (stalk texture) on a smooth ground
            hsv[..., 2] = (rng.integers(0, 2, (1, cols)) * rng.integers(5, 120) + rng.integers(0, 120)).astype(np.uint8)
        stalks = np.where(rng.random((rows, cols)) < 0.5, 255, 0).astype(np.uint8)
        mc = float(rng.choice([0.0, 0.01, 0.02, 0.1, 0.5, 1.0]))
        # the default 7-px window (the kernel's pair-sum path) on two of three cases, any other else
        w = 7 if i % 3 else int(rng.integers(1, 32))
        ref = textured_stalks(stalks, np.ascontiguousarray(hsv[..., 2]), mc, w)
        got = fast.textured_stalks(stalks, hsv, mc, w)
        assert np.array_equal(got, ref), (i, rows, cols, mc, w)
        removed += int(np.count_nonzero(stalks) - np.count_nonzero(ref))
        kept += int(np.count_nonzero(ref))
    assert removed > 1000 and kept > 1000      # both outcomes compared


def test_fast_stand_region_keeps_the_stalks_of_weak_regions_like_the_reference():
    # regions poorer in stalks than min_seed_fraction keep only their (widened) stalks
    from dataclasses import replace
    rp = replace(load_profile(None).region, min_seed_fraction=0.7, stalk_seed_fraction=0.02,
                 min_area_fraction=0.0)
    rng = np.random.default_rng(12)
    changed = 0
    for rows, cols in ((40, 60), (38, 94), (64, 64)):
        colour = np.where(rng.random((rows, cols)) < 0.6, 255, 0).astype(np.uint8)
        stalks = cv2.bitwise_and(colour, np.where(rng.random((rows, cols)) < 0.3, 255, 0).astype(np.uint8))
        lim = rng.integers(1, 30, rows).astype(np.int32)
        ref = stages.stand_region(colour, stalks, rp, 1.0, None, lim)
        assert np.array_equal(fast.stand_region(colour, stalks, rp, 1.0, None, lim), ref)
        off = stages.stand_region(colour, stalks, replace(rp, stalk_seed_fraction=1.0), 1.0, None, lim)
        changed += int(np.count_nonzero(ref != off))
    assert changed > 500


def test_compiled_edge_fit_equals_the_numpy_reference():
    # _kernels.edge_fit (observe's path) against the numpy RANSAC of _fit_edge_points on the
    # same ground points: bit-identical offsets, angles and ends, the same None / corner cases
    import importlib
    import math
    ob = importlib.import_module("wheatnav.vision.observe")
    cam = CameraModel(width=640, height=480)
    h, w = 240, 320
    table = ob._ground_table(cam, h, w)
    row_c = ob._footprint_centre(h, 480)
    hz = cam.horizon_row()
    rng = np.random.default_rng(21)
    kinds = {"none": 0, "corner": 0, "edge": 0}
    for trial in range(300):
        # a noisy left boundary: a line in the image, outliers, rows without crop
        c0, slope = rng.uniform(-50, 330), rng.uniform(-1.5, 1.5)
        left = np.round(c0 + slope * (np.arange(h) - h / 2) + rng.normal(0, rng.choice([0.5, 3, 20]), h))
        left = np.clip(left, -1, w - 1).astype(np.int64)
        drop = rng.random(h) < rng.uniform(0, 0.9)
        left[drop] = -1
        if trial % 7 == 0:
            left[rng.integers(0, h, 30)] = 0          # crop on the image border
        got = ob._fit_edge_rows(None, cam, row_c, None, table=table, left=left)
        r_idx = np.flatnonzero((left > 0) & (row_c > hz + 2))
        ref = None
        if r_idx.size >= 8:
            if r_idx.size > 160:
                r_idx = r_idx[:: int(math.ceil(r_idx.size / 160))]
            dx, dy = table[0][r_idx, left[r_idx]], table[1][r_idx, left[r_idx]]
            ok = np.isfinite(dx) & (dx > 0) & (dx < 30)
            ref = ob._fit_edge_points(dx[ok], dy[ok], 60.0, 0.04, 8)
        assert (got is None) == (ref is None), trial
        if ref is not None:
            assert tuple(got) == tuple(ref), (trial, got, ref)
            kinds["corner" if ref[3] else "edge"] += 1
        else:
            kinds["none"] += 1
    assert min(kinds.values()) >= 10, kinds


def test_compiled_pairwise_sum_is_numpys():
    from wheatnav.vision import _kernels
    rng = np.random.default_rng(22)
    for n in range(0, 489):
        a = rng.standard_normal(n + 3) * rng.choice([1e-6, 1.0, 1e6])
        assert _kernels._pairwise_sum(a, 3, n) == a[3:].sum(), n


def test_nearest_crop_table_equals_the_ray_cast():
    # the looked-up distance of the nearest crop foot right of ahead equals the ray cast one
    import importlib
    ob = importlib.import_module("wheatnav.vision.observe")
    rng = np.random.default_rng(23)
    seen = 0
    for w_in, h_in in ((640, 480), (1280, 720)):
        cam = CameraModel(width=w_in, height=h_in)
        h, w = h_in * 320 // w_in, 320
        ri = stages.source_index(h, h_in)
        ci = stages.source_index(w, w_in)
        table = ob._bottom_distance_table(cam, h, h_in)
        for _ in range(40):
            bot_w = rng.integers(-1, h, w).astype(np.int16)
            bot_w[rng.random(w) < rng.uniform(0, 1)] = -1
            bot = np.where(bot_w >= 0, np.searchsorted(ri, bot_w, "right") - 1, -1)[ci].astype(np.int16)
            ahead = float(rng.uniform(0, w_in))
            ref = ob._nearest_crop_right(cam, bot, ahead)
            got = ob._nearest_crop_right(cam, bot, ahead, bot_w[ci], table)
            assert (got is None) == (ref is None)
            if ref is not None:
                assert got == ref
                seen += 1
    assert seen > 40


def test_short_mean_is_numpys():
    rng = np.random.default_rng(25)
    for n in range(1, 12):
        for _ in range(200):
            v = (rng.standard_normal(n) * rng.choice([1e-3, 1.0, 1e3])).tolist()
            assert fast._mean(v) == float(np.mean(v)), v


def test_fast_sparse_stalks_cut_equals_the_reference():
    # the compiled box counts, their threshold and the 3x3 dilation against OpenCV's
    from dataclasses import replace
    rp0 = load_profile(None).region
    rng = np.random.default_rng(26)
    removed = kept = 0
    for i in range(300):
        # (OpenCV's compare takes a tiny image for a scalar: the reference needs >= 5 px)
        rows, cols = int(rng.integers(5, 70)), int(rng.integers(5, 90))
        region = np.where(rng.random((rows, cols)) < rng.uniform(0, 1), 255, 0).astype(np.uint8)
        stalks = np.where(rng.random((rows, cols)) < rng.uniform(0, 0.6), 255, 0).astype(np.uint8)
        if i % 4 == 0:      # whole columns: the replicated borders count them again
            stalks[:] = 255 * (rng.random((1, cols)) < 0.3)
        rp = replace(rp0, min_stalk_density=float(rng.choice([0.0, 0.1, 0.3, 0.5, 1.0, rng.uniform(0, 1)])),
                     density_window=float(rng.uniform(0.01, 1.0)))
        ref = stages.sparse_stalks_cut(region, stalks, rp)
        got = fast.sparse_stalks_cut(region, stalks, rp)
        assert np.array_equal(got, ref), (i, rows, cols, rp.min_stalk_density, rp.density_window)
        removed += int(np.count_nonzero(region) - np.count_nonzero(ref))
        kept += int(np.count_nonzero(ref))
    assert removed > 5000 and kept > 5000      # both outcomes compared


def test_compiled_colour_thresholds_equal_the_python_reference():
    # Otsu, the blend towards soil_threshold, the band-drop limit and the integer codes of
    # _kernels.colour_thresholds against stages._threshold_from_otsu and its loop
    import math
    from dataclasses import replace

    from wheatnav.vision import _kernels
    base = load_profile(None).colour
    rng = np.random.default_rng(27)
    hists = _random_hists(600, seed=3).astype(np.int64)
    blended = 0
    for _ in range(100):
        p = replace(base, adaptive_range=float(rng.choice([0.0, 0.1, 0.3, 2.0])),
                    min_separability=float(rng.uniform(0, 0.8)), soil_threshold=float(rng.uniform(-1, 1)),
                    band_drop_max=float(rng.choice([-1.0, 0.0, 0.05, 0.5])),
                    score_weight_s=float(rng.uniform(-2, 2)), score_weight_v=float(rng.uniform(-2, 2)))
        p = replace(p, full_separability=float(p.min_separability + rng.choice([0.0, 0.1, 0.3])))
        nb = int(rng.integers(1, 9))
        h = hists[rng.integers(0, len(hists), nb)]
        ad = bool(p.adaptive and p.adaptive_range > 0)
        dpar = np.array([[p.soil_threshold, p.adaptive_range, p.min_separability, p.full_separability,
                          *stages.score_range(p), p.band_drop_max]], np.float64)
        ithr, ts0 = np.empty((1, nb), np.int64), np.empty(nb)
        _kernels.colour_thresholds(h[None], np.array([ad]), dpar, ithr, ts0)
        lo, hi = stages.score_range(p)
        ts = []
        for b in range(nb):
            code, sep = stages.otsu_threshold(h[b])
            t = stages._threshold_from_otsu(float(h[b].sum()), code, sep, p) if ad else float(p.soil_threshold)
            blended += t != p.soil_threshold
            if ts and p.band_drop_max >= 0:
                t = max(t, ts[-1] - p.band_drop_max)
            ts.append(t)
            assert ithr[0, b] == math.floor((t - lo) / (hi - lo) * 255.0)
        assert ts0.tolist() == ts
    assert blended > 50


def test_greener_candidate_is_the_reference_decision():
    # _kernels.greener_candidate is True exactly when stages.greener_cuts finds a band to
    # split (before its image checks): the fast colour stage skips the reference otherwise
    from dataclasses import replace

    from wheatnav.vision import _kernels
    base = load_profile(None).colour
    rng = np.random.default_rng(28)
    stats = []
    for _name, img in _colour_frames():
        work = stages.bgr_to_work(img, 320)
        hsv = cv2.blur(stages.bgr_to_hsv(work), (3, 3))
        edges = stages._band_edges(hsv.shape[0], base.greener_bands)
        for mask in (stages.colour_mask(stages.bgr_to_hsv(work), base, None, None)[0],
                     np.full(hsv.shape[:2], 255, np.uint8)):
            stats.append(stages.greener_stats(cv2.extractChannel(hsv, 0), work, mask, edges))
    for _ in range(100):     # two random hue populations with their own colours
        s = np.zeros((3, 3, 256), np.int64)
        for b in range(3):
            for _k in range(2):
                c = int(rng.integers(0, 256))
                n = rng.integers(0, 500, int(rng.integers(1, 40)))
                s[b, 0, c : c + n.size] += n[: 256 - c]
                s[b, 1, c : c + n.size] += n[: 256 - c] * int(rng.integers(50, 200))
                s[b, 2, c : c + n.size] += n[: 256 - c] * int(rng.integers(50, 200))
        stats.append(s)
    found = 0
    for i, s in enumerate(stats):
        p = base if i % 2 else replace(base, greener_chroma_gap=float(rng.uniform(0, 0.05)),
                                       greener_separability=float(rng.uniform(0.3, 0.8)),
                                       hue_min_deg=float(rng.choice([18.0, 350.0])))
        plan = fast._colour_plan(p, 240)[-1]
        step = 1 + (i // 2) % 2     # sampled statistics: the 64-pixel floor counts pixels
        got = _kernels.greener_candidate(s, *plan, float(step * step))
        assert got == bool(stages.greener_cuts(s, p, None, step)), i
        found += got
    assert 10 < found < len(stats) - 10     # both outcomes compared


def test_fast_bgr_to_work_equals_the_reference():
    # the compiled 2x2 means against OpenCV's INTER_AREA halvings (and its final resize)
    rng = np.random.default_rng(29)
    shapes = [(480, 640, 320), (720, 1280, 320), (1080, 1920, 320), (600, 800, 320), (481, 640, 320)]
    shapes += [(int(rng.integers(2, 300)), int(rng.integers(2, 400)), int(rng.integers(1, 200))) for _ in range(120)]
    halved = 0
    for i, (rows, cols, w) in enumerate(shapes):
        img = rng.integers(0, 256, (rows, cols, 3), dtype=np.uint8)
        if i % 3 == 0:
            img = img[:, ::-1]      # a strided view
        ref = stages.bgr_to_work(img, w)
        got = fast.bgr_to_work(img, w)
        assert got.shape == ref.shape and np.array_equal(got, ref), (rows, cols, w)
        halved += cols >= 2 * w and rows % 2 == 0 and cols % 2 == 0
        if rows % 2 == 0 and cols % 2 == 0:
            # both compiled halvings (with the prefetch and the plain fallback) against OpenCV
            half = cv2.resize(img, (cols // 2, rows // 2), interpolation=cv2.INTER_AREA)
            for kernel in (_kernels.half_bgr, _kernels.half_bgr_plain):
                out = np.empty_like(half)
                kernel(np.ascontiguousarray(img), out)
                assert np.array_equal(out, half), (rows, cols, kernel)
    assert halved > 20


@pytest.mark.parametrize("shape,size", [((240, 320), (640, 480)), ((180, 320), (1280, 720)),
                                        ((37, 53), (106, 74)), ((37, 53), (212, 148)),
                                        ((240, 320), (800, 600)), ((240, 320), (640, 481)), ((5, 7), (5, 7))])
def test_fast_work_to_input_equals_the_reference(shape, size):
    rng = np.random.default_rng(shape[1])
    m = rng.integers(0, 256, shape, dtype=np.uint8)   # any bytes, not only {0, 255}
    for mask in (m, m[:, ::-1]):                       # also a strided view
        got = fast.work_to_input(mask, size[1], size[0])
        assert got.flags.c_contiguous and np.array_equal(got, stages.work_to_input(mask, size[1], size[0]))


def test_compiled_3x3_closing_and_halves_equal_opencv():
    # _kernels.close3_halves (fast.stand_region at the default 3x3 join) against OpenCV's
    # closing with replicated borders and region_halves
    from wheatnav.vision import _kernels
    k3 = cv2.getStructuringElement(cv2.MORPH_RECT, (3, 3))
    rng = np.random.default_rng(30)
    changed = 0
    for _ in range(200):
        rows, cols = 2 * int(rng.integers(1, 40)), 2 * int(rng.integers(1, 50))
        colour = np.where(rng.random((rows, cols)) < rng.uniform(0, 1), 255, 0).astype(np.uint8)
        stalks = colour & np.where(rng.random((rows, cols)) < 0.3, 255, 0).astype(np.uint8)
        ref = cv2.morphologyEx(colour, cv2.MORPH_CLOSE, k3, borderType=cv2.BORDER_REPLICATE)
        changed += int(np.count_nonzero(ref != colour))
        small, seeds = np.empty((rows // 2, cols // 2), np.uint8), np.empty((rows // 2, cols // 2), np.uint8)
        _kernels.region_halves(ref, stalks, small, seeds)
        got = [np.empty_like(colour), np.empty_like(small), np.empty_like(seeds)]
        _kernels.close3_halves(colour, stalks, *got)
        assert all(np.array_equal(g, r) for g, r in zip(got, (ref, small, seeds), strict=True))
    assert changed > 1000        # the closing does fill gaps


_GREEN_VARIANTS = (
    {}, {"crop_green_rows_px": 1}, {"crop_green_rows_px": 3}, {"crop_green_rows_px": 31},
    {"crop_green_group_rows": 2}, {"crop_green_group_rows": 2, "crop_green_rows_px": 1},
    {"crop_green_group_rows": 3, "crop_green_rows_px": 9}, {"crop_green_group_rows": 4},
    {"crop_green_noise": 0.0}, {"crop_green_spread": 0.0, "crop_green_margin_deg": 2.0},
    {"greener_bands": 1}, {"greener_bands": 8}, {"crop_green_among_px": 3},
    {"crop_green_sample": True}, {"crop_green_sample": True, "crop_green_group_rows": 2},
    {"crop_green_sample": True, "crop_green_group_rows": 3, "crop_green_rows_px": 9},
    {"crop_green_sample": True, "greener_bands": 8},
)


@pytest.mark.parametrize("variant", _GREEN_VARIANTS, ids=lambda v: ",".join(f"{k}={x}" for k, x in v.items()) or "default")
def test_fast_green_among_crop_equals_the_reference(variant):
    from dataclasses import replace
    params = replace(load_profile(None).colour, **variant)
    rng = np.random.default_rng(21)
    found = 0
    for name, img in _colour_frames():
        work = stages.bgr_to_work(img, 320)
        for density in (0.3, 0.9, 1.0):
            region = np.where(rng.random(work.shape[:2]) < density, 255, 0).astype(np.uint8)
            # a few green plants (columns of hue ~75 deg) among the crop
            plants = work.copy()
            for c in rng.integers(0, work.shape[1], 4):
                plants[:, c:c + 2] = (40, 170, 120)
            # and overexposed ones (G clipped: no sure hue, kept) beside them
            bright = plants.copy()
            for c in rng.integers(0, work.shape[1], 4):
                bright[rng.integers(0, work.shape[0]):, c:c + 2] = (60, 255, 150)
            for im in (work, plants, bright):
                ref = stages.green_among_crop(im, region, params)
                got = fast.green_among_crop(im, region, params)
                assert (ref is None) == (got is None), name
                if ref is not None:
                    assert np.array_equal(got, ref), name
                    found += int(np.count_nonzero(ref) > 0)
                # the region without them, as observe() takes it (one pass, no green image)
                kept = fast.drop_green_among_crop(im, region, params)
                assert np.array_equal(kept, stages.drop_green(region, ref)), name
                assert (kept is region) == (ref is None), name
    assert found >= 4


@pytest.mark.parametrize("k", (1, 3, 7, 31))
@pytest.mark.parametrize("rows", (37, 40))
@pytest.mark.parametrize("g", (1, 2, 4))
@pytest.mark.parametrize("s", (1, 2, 3))
def test_fast_green_groups_equal_the_reference(k, rows, g, s):
    # _kernels.green_groups: the column means of each row group's window, its region groups
    # and noise histogram, as stages.green_among_crop forms them with OpenCV and numpy
    from dataclasses import replace
    params = replace(load_profile(None).colour, crop_green_rows_px=k, crop_green_group_rows=g)
    rng = np.random.default_rng(k + rows + g)
    img = rng.integers(0, 256, (rows, 29, 3), dtype=np.uint8)
    region = np.where(rng.random((rows, 29)) < 0.7, 255, 0).astype(np.uint8)
    d = stages.green_rows(params)
    assert d >= g and (d - g) % 2 == 0
    ng, cols = rows // g, 29
    avg = np.empty((ng, cols, 3), np.uint8)
    on, touch = np.empty((ng, cols), np.uint8), np.empty((ng, cols), np.uint8)
    steps = np.zeros(256, np.int64)
    _kernels.green_groups(img.reshape(rows, cols * 3), region, g, d, fast._mean_rcp(d), avg.reshape(ng, cols * 3),
                          on, touch, steps, s)
    box = cv2.boxFilter(img, cv2.CV_16U, (1, d), anchor=(0, (d - g) // 2), normalize=False,
                        borderType=cv2.BORDER_REPLICATE)
    assert np.array_equal(avg, ((box[0:g * ng:g].astype(np.uint32) + d // 2) // d).astype(np.uint8))
    grp = region[:g * ng].reshape(ng, g, cols)
    if g == 1:
        # groups of one row are the region's rows: the caller passes the region itself
        on = touch = region
    assert np.array_equal(on > 0, grp.min(axis=1) > 0) and np.array_equal(touch > 0, grp.max(axis=1) > 0)
    # the noise's steps from every s-th group and column (s 1: all)
    first = np.arange(0, ng, s) * g
    first = first[first + 1 < rows]
    both = (region[first, ::s] > 0) & (region[first + 1, ::s] > 0)
    gg = img[:, ::s, 1].astype(np.int16)
    assert np.array_equal(steps, np.bincount(np.abs(gg[first + 1] - gg[first])[both], minlength=256))
    assert steps.sum() > 0


def test_greener_statistics_come_from_the_sample():
    # the colour stage's greener statistics are taken on every step-th row and column (from
    # 0) while every pixel is classified: the compiled pass (both of its summing paths) and
    # the reference agree, and a sampled count stands for step ** 2 pixels at the 64-px floor
    rng = np.random.default_rng(41)
    for rows, cols, step in ((300, 500, 1), (300, 500, 2), (37, 23, 2), (29, 31, 3), (16, 16, 1)):
        hsv = rng.integers(0, 256, (rows, cols, 3), dtype=np.uint8)
        bgr = rng.integers(0, 256, (rows, cols, 3), dtype=np.uint8)
        hue_lut = np.where(rng.random(256) < 0.7, 255, 0).astype(np.uint8)
        plane = np.where(rng.random(65536) < 0.6, 255, 0).astype(np.uint8)
        scores = rng.integers(0, 256, (1, 65536)).astype(np.uint8)
        thr = np.array([[100]], np.int64)
        gedges = stages._band_edges(rows, 3)
        gband = np.repeat(np.arange(len(gedges) - 1), np.diff(gedges)).astype(np.int64)
        out, hue = np.empty((rows, cols), np.uint8), np.empty((rows, cols), np.uint8)
        gstats = np.zeros((len(gedges) - 1, 3, 256), np.int64)
        _kernels.colour_threshold(hsv, hue_lut, plane, scores, np.zeros(rows, np.int64), thr, bgr, gband,
                                  step, out, hue, gstats)
        key = (hsv[..., 1].astype(np.intp) << 8) | hsv[..., 2]
        want = np.where((hue_lut[hsv[..., 0]] > 0) & (plane[key] > 0) & (scores[0][key] > 100), 255, 0)
        assert np.array_equal(out, want) and np.array_equal(hue, hsv[..., 0])   # every pixel
        ref = stages.greener_stats(hue, bgr, out, gedges, step)
        assert np.array_equal(gstats, ref)
        sub = stages.greener_stats(hue[::step, ::step], bgr[::step, ::step], out[::step, ::step],
                                   [-(-e // step) for e in gedges])
        assert np.array_equal(ref, sub)
        assert int(ref[:, 0].sum()) == cv2.countNonZero(out[::step, ::step])
    # 20 sampled pixels of each of two hue populations: too few at step 1, 80 px each at step 2
    p = load_profile(None).colour
    lo = int(round(p.hue_min_deg * 256.0 / 360.0)) % 256
    s = np.zeros((1, 3, 256), np.int64)
    for c, g, r in ((lo + 2, 120, 200), (lo + 30, 200, 120)):
        s[0, :, c] = (20, 20 * g, 20 * r)
    assert stages.greener_cuts(s, p, None, 1) == {}
    assert list(stages.greener_cuts(s, p, None, 2)) == [0]
    assert [_kernels.greener_candidate(s, *fast._colour_plan(p, 240)[-1], w) for w in (1.0, 4.0)] == [False, True]


def test_fast_texture_and_soil_cut_equal_the_reference():
    # fast.texture_and_soil_cut (fused into the compiled texture gate) and fast.shaded_soil_cut
    # against stages.shaded_soil_cut on shadow.texture_map: random sizes, bands, windows, masks
    from dataclasses import replace

    from wheatnav.vision.shadow import texture_map
    base = load_profile(None).colour
    rng = np.random.default_rng(31)
    dropped = same = 0
    for i in range(120):
        rows, cols = ((240, 320) if i % 10 == 0 else (int(rng.integers(1, 70)), int(rng.integers(1, 70))))
        hsv = rng.integers(0, 256, (rows, cols, 3), dtype=np.uint8)
        hsv[..., 0] = np.where(rng.random((rows, cols)) < 0.8, rng.integers(15, 35), hsv[..., 0])
        if i % 2:   # flat patches (shadows) beside vertical stripes (stalk texture)
            hsv[..., 2] = (rng.integers(0, 2, (1, cols)) * rng.integers(5, 120) + rng.integers(0, 120)).astype(np.uint8)
            hsv[rows // 2:, :, 2] = rng.integers(20, 200)
        hsv[..., 1] = rng.integers(0, 256) // 2 + rng.integers(0, 128, (rows, cols))
        colour = np.where(rng.random((rows, cols)) < rng.uniform(0.2, 0.95), 255, 0).astype(np.uint8)
        params = replace(base, threshold_bands=int(rng.integers(1, 5)))
        mc = float(rng.choice([0.0, 0.01, 0.02, 0.1, 0.5]))
        w = 7 if i % 3 else int(rng.integers(1, 32))
        tex_ref = texture_map(np.ascontiguousarray(hsv[..., 2]), mc, w)
        ref = stages.shaded_soil_cut(hsv, colour, tex_ref, params)
        tex, got = fast.texture_and_soil_cut(hsv, colour, params, mc, w)
        assert np.array_equal(tex, tex_ref), (i, rows, cols, mc, w)
        assert np.array_equal(got, ref), (i, rows, cols, mc, w)
        assert np.array_equal(fast.shaded_soil_cut(hsv, colour, tex_ref, params), ref)
        assert np.array_equal(fast.texture_map(hsv, mc, w), tex_ref)
        n = int(np.count_nonzero(colour) - np.count_nonzero(ref))
        dropped += n
        same += n == 0
    assert dropped > 1000 and same > 5      # both outcomes compared
