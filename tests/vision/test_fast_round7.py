"""Speed round 7 of the fast path: the green stage's interleaved noise histogram and its
candidate-free rows, bit for bit what the reference computes (the shadow test's 7-px pair sums:
``test_equivalence.test_fast_textured_stalks_equals_the_reference``)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from wheatnav.vision import _kernels, fast, stages
from wheatnav.vision.profile import load_profile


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
