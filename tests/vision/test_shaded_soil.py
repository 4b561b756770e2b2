"""Cast shadows on soil of wheat's colour (`stages.shaded_soil_cut`): exact answers on tiny images."""

from dataclasses import replace

import numpy as np
import pytest

from wheatnav.vision import fast, stages
from wheatnav.vision.profile import load_profile
from wheatnav.vision.shadow import texture_map, textured_stalks

HUE_IN = 25      # 35.2 deg: inside the default wedge 18-50 deg
HUE_GREEN = 100  # 140.6 deg: outside


def _params(bands: int):
    return replace(load_profile(None).colour, threshold_bands=bands)


def _scene():
    # 16 x 8 (two bands of 8 rows), crop-coloured mask on the left half, soil of crop-like hue
    # on the right half; the soil's S: 80 in rows 0-3, 100 in 4-7, 120 in 8-11, 140 in 12-15
    # (the 2-px soil sampling reads rows 0, 2, ..., 14 of columns 4 and 6)
    hsv = np.zeros((16, 8, 3), np.uint8)
    hsv[..., 0] = HUE_IN
    hsv[..., 2] = 120
    for r in range(16):
        hsv[r, 4:, 1] = (80, 100, 120, 140)[r // 4]
    hsv[:, 0, 1] = 90     # crop-coloured, flat, less saturated than the soil: a shadow
    hsv[:, 1, 1] = 100
    hsv[:, 2, 1] = 90     # as column 0 but textured
    hsv[:, 3, 1] = 150    # more saturated than the soil (shaded wheat)
    colour = np.zeros((16, 8), np.uint8)
    colour[:, :4] = 255
    textured = np.zeros((16, 8), np.uint8)
    textured[:, 2] = 255
    return hsv, colour, textured


def test_soil_median_is_the_lower_median_of_the_sampled_soil():
    hsv, colour, _ = _scene()
    assert stages.soil_sample_step(16, 8) == 2
    # one band: 4 x 80, 4 x 100, 4 x 120, 4 x 140 -> the 8th of 16
    assert stages.soil_saturation(hsv, colour, _params(1), (0, 16), 2).tolist() == [100]
    # two bands: (4 x 80, 4 x 100) -> 80, (4 x 120, 4 x 140) -> 120
    assert stages.soil_saturation(hsv, colour, _params(2), (0, 8, 16), 2).tolist() == [80, 120]
    # soil outside the hue wedge is not soil of crop-like hue: column 6 green leaves column 4
    g = hsv.copy()
    g[:, 6, 0] = HUE_GREEN
    assert stages.soil_saturation(g, colour, _params(2), (0, 8, 16), 2).tolist() == [80, 120]
    g[8:, 4, 0] = HUE_GREEN
    assert stages.soil_saturation(g, colour, _params(2), (0, 8, 16), 2).tolist() == [80, -1]


def test_soil_median_needs_a_twentieth_of_the_samples():
    hsv = np.zeros((16, 16, 3), np.uint8)
    hsv[..., 0] = HUE_IN
    hsv[..., 1] = 60
    colour = np.full((16, 16), 255, np.uint8)
    colour[0, 0] = 0                      # 1 soil sample of 64 (2-px grid): no soil population
    assert stages.soil_saturation(hsv, colour, _params(1), (0, 16), 2).tolist() == [-1]
    colour[0, 2] = colour[0, 4] = colour[0, 6] = 0   # 4 of 64 >= 64 / 20
    assert stages.soil_saturation(hsv, colour, _params(1), (0, 16), 2).tolist() == [60]


def test_flat_pixels_less_saturated_than_the_soil_are_dropped_exactly():
    hsv, colour, textured = _scene()
    out = stages.shaded_soil_cut(hsv, colour, textured, _params(1))
    want = colour.copy()
    want[:, 0] = 0        # S 90 < 100, flat
    assert np.array_equal(out, want)
    assert np.array_equal(colour[:, :4], np.full((16, 4), 255, np.uint8))     # input untouched
    # two bands, medians 80 (rows 0-7) and 120 (rows 8-15): column 0 (90) and column 1 (100)
    # drop in the lower band only; the textured column 2 and the saturated column 3 stay
    out2 = stages.shaded_soil_cut(hsv, colour, textured, _params(2))
    want2 = colour.copy()
    want2[8:, 0] = want2[8:, 1] = 0
    assert np.array_equal(out2, want2)
    assert np.array_equal(fast.shaded_soil_cut(hsv, colour, textured, _params(2)), want2)


def test_a_band_without_soil_cuts_nothing_and_returns_the_mask_itself():
    hsv, colour, textured = _scene()
    full = np.full_like(colour, 255)
    assert stages.shaded_soil_cut(hsv, full, textured, _params(1)) is full
    assert fast.shaded_soil_cut(hsv, full, textured, _params(1)) is full
    # nothing below the median: the same array back
    hsv2 = hsv.copy()
    hsv2[:, :4, 1] = 200
    assert stages.shaded_soil_cut(hsv2, colour, textured, _params(1)) is colour


def test_texture_map_is_the_gate_of_textured_stalks():
    rng = np.random.default_rng(3)
    v = rng.integers(60, 200, (20, 30), dtype=np.uint8)
    v[:, ::2] = 100                       # some flat, some textured
    v[10:, :] = 120
    stalks = np.where(rng.random((20, 30)) < 0.5, 255, 0).astype(np.uint8)
    tm = texture_map(v, 0.02, 7)
    assert set(np.unique(tm)) <= {0, 255} and 0 < np.count_nonzero(tm) < tm.size
    assert np.array_equal(np.bitwise_and(stalks, tm), textured_stalks(stalks, v, 0.02, 7))
    # one-pixel stems stepping 50 over 100/150: textured everywhere; a uniform surface nowhere
    stems = np.tile(np.array([100, 150], np.uint8), (9, 6))
    assert np.count_nonzero(texture_map(stems, 0.3, 3)) == stems.size
    assert np.count_nonzero(texture_map(np.full((9, 12), 80, np.uint8), 0.001, 3)) == 0


def test_bad_arguments_name_the_value():
    hsv, colour, textured = _scene()
    with pytest.raises(ValueError, match="differ in shape"):
        stages.shaded_soil_cut(hsv, colour[:, :5], textured, _params(1))
    with pytest.raises(ValueError, match="min_contrast"):
        texture_map(hsv[..., 2].copy(), 1.5, 7)
    with pytest.raises(ValueError, match="window_px"):
        fast.texture_and_soil_cut(hsv, colour, _params(1), 0.02, 0)
