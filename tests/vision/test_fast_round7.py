"""Speed round 7 of the fast path: the working image's HSV value from the resampling pass, the
shadow test's 7-px boxes as pair sums, the green stage's interleaved noise histogram and its
candidate-free rows, each bit for bit what the reference computes."""

from __future__ import annotations

from dataclasses import replace

import cv2
import numpy as np
import pytest

from wheatnav.vision import _kernels, fast, stages
from wheatnav.vision.profile import load_profile
from wheatnav.vision.shadow import textured_stalks


@pytest.mark.parametrize("shape", [(480, 640), (720, 1280), (960, 1280), (240, 320), (482, 642), (481, 640),
                                   (200, 300), (6, 8), (2, 642)])
def test_work_value_is_the_hsv_value_of_the_working_image(shape):
    # the value plane comes from the last 2x halving, where the halvings alone make the
    # working image; None where a final INTER_AREA resize or no resampling does
    rng = np.random.default_rng(shape[0] * 7 + shape[1])
    img = rng.integers(0, 256, (*shape, 3), dtype=np.uint8)
    work, value = fast.bgr_to_work_value(img, 320)
    ref = stages.bgr_to_work(img, 320)
    assert work.dtype == np.uint8 and np.array_equal(work, ref)
    halvings_only = shape[1] > 320 and all(
        n % (shape[1] // 320) == 0 and n // (shape[1] // 320) == m
        for n, m in zip(shape, stages.work_size(*shape, 320)[::-1], strict=True))
    assert (value is not None) == halvings_only
    if value is not None:
        assert value.shape == ref.shape[:2] and value.flags.c_contiguous
        assert np.array_equal(value, cv2.cvtColor(ref, cv2.COLOR_BGR2HSV_FULL)[..., 2])


def test_work_value_covers_every_colour():
    # cvtColor's V is max(B, G, R) for all 2^24 colours, and the halving's value plane is the
    # largest channel of the pixel it writes (random frames with saturated and dark pixels)
    c = np.arange(1 << 24, dtype=np.uint32)
    colours = np.stack([(c >> 16) & 255, (c >> 8) & 255, c & 255], -1).astype(np.uint8).reshape(4096, 4096, 3)
    assert np.array_equal(cv2.cvtColor(colours, cv2.COLOR_BGR2HSV_FULL)[..., 2], colours.max(axis=2))
    rng = np.random.default_rng(12)
    for shape in ((480, 640), (64, 642), (2, 2)):
        img = rng.choice(np.array([0, 1, 2, 127, 128, 253, 254, 255], np.uint8), (*shape, 3))
        half = np.empty((shape[0] // 2, shape[1] // 2, 3), np.uint8)
        val = np.empty(half.shape[:2], np.uint8)
        for kernel in (_kernels.half_bgr_value, _kernels.half_bgr_value_plain):
            kernel(img, half, val)
            ref = cv2.resize(img, (shape[1] // 2, shape[0] // 2), interpolation=cv2.INTER_AREA)
            assert np.array_equal(half, ref) and np.array_equal(val, half.max(axis=2))


def test_shadow_test_with_the_value_plane_and_the_7px_window():
    # the default window (7 px: pair sums) and any other, with and without the caller's value
    # plane, against the reference's OpenCV box filters
    rng = np.random.default_rng(77)
    removed = kept = 0
    for i in range(120):
        rows, cols = int(rng.integers(1, 70)), int(rng.integers(1, 70))
        hsv = rng.integers(0, 256, (rows, cols, 3), dtype=np.uint8)
        if i % 2:   # vertical stripes (stalk texture) on a smooth ground
            hsv[..., 2] = (rng.integers(0, 2, (1, cols)) * rng.integers(5, 120) + rng.integers(0, 120)).astype(np.uint8)
        stalks = np.where(rng.random((rows, cols)) < 0.5, 255, 0).astype(np.uint8)
        mc = float(rng.choice([0.01, 0.02, 0.05, 0.2]))
        w = 7 if i % 3 else int(rng.integers(1, 16))
        v = np.ascontiguousarray(hsv[..., 2])
        ref = textured_stalks(stalks, v, mc, w)
        assert np.array_equal(fast.textured_stalks(stalks, hsv, mc, w), ref), (i, rows, cols, mc, w)
        assert np.array_equal(fast.textured_stalks(stalks, hsv, mc, w, v), ref), (i, rows, cols, mc, w)
        removed += int(np.count_nonzero(stalks) - np.count_nonzero(ref))
        kept += int(np.count_nonzero(ref))
    assert removed > 1000 and kept > 1000


def test_value_plane_kernel_is_the_third_channel():
    rng = np.random.default_rng(5)
    hsv = rng.integers(0, 256, (37, 53, 3), dtype=np.uint8)
    out = np.empty((37, 53), np.uint8)
    _kernels.value_plane(hsv, out)
    assert np.array_equal(out, hsv[..., 2])


@pytest.mark.parametrize("g", (1, 2))
def test_green_noise_histogram_and_rare_candidates(g):
    # the noise histogram (four interleaved copies, spare bins for pixels off the region)
    # equals a bincount on smooth images (small steps, long runs of one bin: the case the
    # copies are for), and the decision with a few green columns equals the reference's
    params = replace(load_profile(None).colour, crop_green_group_rows=g)
    rng = np.random.default_rng(9 + g)
    rows, cols = 120, 160
    base = np.clip(rng.normal((40, 150, 190), 3, (rows, cols, 3)), 0, 255).astype(np.uint8)
    region = np.zeros((rows, cols), np.uint8)
    region[10:110, 20:150] = 255
    region[rng.random((rows, cols)) < 0.05] = 0
    d = stages.green_rows(params)
    ng = rows // g
    avg = np.empty((ng, cols * 3), np.uint8)
    on, touch = (region, region) if g == 1 else (np.empty((ng, cols), np.uint8), np.empty((ng, cols), np.uint8))
    steps = np.zeros(256, np.int64)
    _kernels.green_groups(base.reshape(rows, cols * 3), region, g, d, fast._mean_rcp(d), avg, on, touch, steps)
    first = np.arange(ng) * g
    first = first[first + 1 < rows]
    both = (region[first] > 0) & (region[first + 1] > 0)
    gg = base[:, :, 1].astype(np.int16)
    want = np.bincount(np.abs(gg[first + 1] - gg[first])[both], minlength=256)
    assert np.array_equal(steps, want) and want[:8].sum() > 0.9 * want.sum()
    plants = base.copy()
    plants[30:90, 60:62] = (40, 170, 120)          # two green columns among the crop
    for im in (base, plants):
        ref = stages.green_among_crop(im, region, params)
        got = fast.green_among_crop(im, region, params)
        assert (ref is None) == (got is None)
        if ref is not None:
            assert np.array_equal(got, ref)
        assert np.array_equal(fast.drop_green_among_crop(im, region, params), stages.drop_green(region, ref))
    green = stages.green_among_crop(plants, region, params)
    assert green is not None and 0 < np.count_nonzero(green[:, 60:62]) == np.count_nonzero(green)
