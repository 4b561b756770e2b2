"""Speed round 7 of the fast path: the shadow test's 7-px boxes as pair sums, the green stage's
interleaved noise histogram and its candidate-free rows, each bit for bit what the reference
computes."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from wheatnav.vision import _kernels, fast, stages
from wheatnav.vision.profile import load_profile
from wheatnav.vision.shadow import textured_stalks


def test_shadow_test_with_the_7px_window():
    # the default window (7 px: pair sums) and any other against the reference's OpenCV box
    # filters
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
        removed += int(np.count_nonzero(stalks) - np.count_nonzero(ref))
        kept += int(np.count_nonzero(ref))
    assert removed > 1000 and kept > 1000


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
