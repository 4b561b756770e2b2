"""The shadow test: stalk pixels need stalk texture (exact answers on tiny hand-made images)."""

import numpy as np
import pytest

from wheatnav.vision.shadow import relative_contrast, textured_stalks


def test_uniform_surface_has_no_contrast():
    v = np.full((9, 12), 80, np.uint8)
    assert np.array_equal(relative_contrast(v, 3), np.zeros((9, 12), np.float32))


def test_one_pixel_stems_step_over_brightness_exactly():
    # columns alternate 100 / 150 (one-pixel stems): every forward step is 50
    v = np.tile(np.array([100, 150], np.uint8), (4, 3))
    rc = relative_contrast(v, 1)
    assert rc.shape == (4, 6)
    assert np.allclose(rc[:, 0::2], 0.5) and np.allclose(rc[:, 1::2], 50 / 150)
    # a 3x3 box: steps are 50 everywhere, mean brightness (2*100 + 150)/3 or (100 + 2*150)/3
    rc3 = relative_contrast(v, 3)
    assert np.allclose(rc3[:, 1:5:2], 50 / (350 / 3)) and np.allclose(rc3[:, 2:5:2], 50 / (400 / 3))


def test_horizontal_stripes_and_isolated_noise_are_not_stalk_texture():
    h = np.tile(np.array([[100], [150]], np.uint8), (3, 8))       # rows alternate: no vertical steps
    assert np.array_equal(relative_contrast(h, 3), np.zeros(h.shape, np.float32))
    # one bright pixel in a 3-row column average: 30/3 = 10 of step on either side of it
    v = np.full((3, 5), 100, np.uint8)
    v[1, 2] = 130
    rc = relative_contrast(v, 1)      # window 1: no column averaging, step 30 at cols 1 and 2
    assert rc[1, 1] == pytest.approx(30 / 100) and rc[1, 2] == pytest.approx(30 / 130)
    assert rc[0, 1] == 0 and rc[1, 3] == 0
    rc3 = relative_contrast(v, 3)
    assert rc3[1, 0] == pytest.approx((10 / 3) / 100)             # mean step of 10, 0, 0 in the box


def test_black_is_zero_not_nan():
    assert np.array_equal(relative_contrast(np.zeros((5, 5), np.uint8), 3), np.zeros((5, 5), np.float32))


def test_textured_stalks_drop_runs_on_a_flat_patch_only():
    v = np.full((20, 20), 60, np.uint8)                  # a flat shadow on the left
    v[:, 10:] = np.tile(np.array([100, 140], np.uint8), (20, 5))  # stems on the right
    stalks = np.zeros((20, 20), np.uint8)
    stalks[:, 3] = 255                                   # a "run" in the uniform shadow
    stalks[:, 15] = 255                                  # a real stalk among stems
    out = textured_stalks(stalks, v, 0.02, 3)
    assert not out[:, 3].any()
    assert np.array_equal(out[:, 15], stalks[:, 15])
    assert textured_stalks(stalks, v, 0.0, 3) is stalks  # off: the input itself
    assert stalks[:, 3].all()                            # input not modified


def test_bad_arguments_name_the_value():
    v = np.zeros((4, 4), np.uint8)
    with pytest.raises(ValueError, match="min_contrast=1.5"):
        textured_stalks(v, v, 1.5, 3)
    with pytest.raises(ValueError, match="differ in shape"):
        textured_stalks(np.zeros((4, 5), np.uint8), v, 0.1, 3)
    with pytest.raises(ValueError, match="window_px=0"):
        relative_contrast(v, 0)
    with pytest.raises(ValueError, match="value"):
        relative_contrast(np.zeros((4, 4), np.float32), 3)


def test_default_region_needs_a_quarter_of_stalk_pixels_else_keeps_only_its_stalks():
    # a crop-coloured block whose stalks run only along its left edge (10 %: a shadow's rim, or
    # a thin remnant of crop joined to a shadow) keeps only those stalks; the same block with
    # stalks over 35 % of it is a stand, kept whole
    from dataclasses import replace

    from wheatnav.vision.profile import RegionParams
    from wheatnav.vision.stages import stand_region

    p = replace(RegionParams(), join_width_px=0, join_height_px=0, foot_width_px=0, close_width_px=0,
                close_height_px=0, min_area_fraction=0.0)
    assert (p.min_seed_fraction, p.stalk_seed_fraction) == (0.25, 0.05)
    colour = np.zeros((60, 60), np.uint8)
    colour[10:50, 10:50] = 255
    rim = np.zeros_like(colour)
    rim[10:50, 10:14] = 255                   # 4 of 40 columns
    out = stand_region(colour, rim, p)
    assert out[10:50, 10:14].all() and not out[:, 18:].any() and not out[:8].any()
    assert not stand_region(colour, rim, replace(p, stalk_seed_fraction=0.25)).any()   # tier off
    assert not stand_region(colour, rim, replace(p, stalk_seed_fraction=0.15)).any()   # 10 % < 15 %
    stand = np.zeros_like(colour)
    stand[10:50, 10:50:3] = 255               # every third column: 14 of 40
    assert stand_region(colour, stand, p)[10:50, 10:50].all()


def test_weak_region_stalks_exact():
    from wheatnav.vision.shadow import weak_region_stalks

    labels = np.zeros((6, 8), np.int32)
    labels[1:5, 1:4] = 1                      # 12 px, 2 stalk px: 17 %
    labels[1:5, 5:8] = 2                      # 12 px, kept whole already
    stalks = np.zeros((6, 8), np.uint8)
    stalks[2, 2] = stalks[3, 2] = 255
    stalks[1:5, 6] = 255
    seeds = np.array([0.0, 2.0, 4.0])
    area = np.array([16.0, 12.0, 12.0])
    keep = np.array([False, False, True])
    out = weak_region_stalks(labels, seeds, area, stalks, keep, 0.1, 0.0)
    want = np.zeros((6, 8), np.uint8)
    want[1:5, 1:4] = 255                      # the stalks widened by one pixel, cut to region 1
    assert np.array_equal(out, want)
    assert weak_region_stalks(labels, seeds, area, stalks, keep, 0.2, 0.0) is None   # 17 % < 20 %
    assert weak_region_stalks(labels, seeds, area, stalks, keep, 0.1, 13.0) is None  # too small
