import math
from dataclasses import replace

import cv2
import numpy as np
import pytest

from wheatnav.camera import CameraModel
from wheatnav.vision import stages
from wheatnav.vision.profile import ColourParams, LineParams, RegionParams


def hsv_of(bgr_list):
    img = np.array([bgr_list], dtype=np.uint8)
    return cv2.cvtColor(img, cv2.COLOR_BGR2HSV_FULL)


@pytest.mark.parametrize("lo,hi,hue,inside", [
    (350, 20, 355, True), (350, 20, 0, True), (350, 20, 19.9, True), (350, 20, 30, False),
    (350, 20, 340, False), (20, 60, 40, True), (20, 60, 10, False), (20, 60, 61, False),
    (0, 360, 123, True), (300, 300, 300, True), (300, 300, 301, False),
])
def test_hue_in_wedge_wraps_through_zero(lo, hi, hue, inside):
    assert bool(stages.hue_in_wedge(hue, lo, hi)) is inside


def test_hue_wedge_mask_on_pure_colours_with_wraparound():
    # red 0 deg, orange ~30, yellow 60, green 120, magenta 300
    px = [(0, 0, 255), (0, 128, 255), (0, 255, 255), (0, 255, 0), (255, 0, 255)]
    hsv = hsv_of(px)
    wrap = stages.hue_wedge_mask(hsv, ColourParams(hue_min_deg=330, hue_max_deg=40))
    assert wrap[0].tolist() == [255, 255, 0, 0, 0]
    plain = stages.hue_wedge_mask(hsv, ColourParams(hue_min_deg=20, hue_max_deg=70))
    assert plain[0].tolist() == [0, 255, 255, 0, 0]
    wide = stages.hue_wedge_mask(hsv, ColourParams(hue_min_deg=290, hue_max_deg=130))
    assert wide[0].tolist() == [255, 255, 255, 255, 255]


def test_shade_plane_side_exact():
    # gray pixels: S = 0, V = 0.2, 0.5, 0.8 ; saturated yellow S = 1, V = 0.3
    px = [(51, 51, 51), (128, 128, 128), (204, 204, 204), (0, 77, 77)]
    hsv = hsv_of(px)
    above = stages.shade_plane_mask(hsv, ColourParams(plane_a=0.5, plane_b=0.6, plane_side="above"))
    below = stages.shade_plane_mask(hsv, ColourParams(plane_a=0.5, plane_b=0.6, plane_side="below"))
    # a*S + V: 0.2, 0.5, 0.8, 0.8
    assert above[0].tolist() == [0, 0, 255, 255]
    assert below[0].tolist() == [255, 255, 0, 0]
    neg = stages.shade_plane_mask(hsv, ColourParams(plane_a=-1.0, plane_b=0.1, plane_side="above"))
    # -S + V: 0.2, 0.5, 0.8, -0.7
    assert neg[0].tolist() == [255, 255, 255, 0]


def test_otsu_threshold_splits_two_modes():
    hist = np.zeros(256)
    hist[60:70] = 100
    hist[180:190] = 50
    k, sep = stages.otsu_threshold(hist)
    assert 69 <= k < 180
    assert sep > 0.9
    one = np.zeros(256)
    one[100] = 10
    assert stages.otsu_threshold(one)[1] == 0.0


def test_soil_threshold_adapts_within_range_and_falls_back():
    p = ColourParams(score_weight_s=0.0, score_weight_v=1.0, soil_threshold=0.5, adaptive=True,
                     adaptive_range=0.2)
    score = np.zeros((40, 40), np.uint8)
    score[:, :20] = 100
    score[:, 20:] = 170  # boundary between 100 and 170 -> ~0.39-0.67
    cand = np.full_like(score, 255)
    t = stages.soil_threshold(score, cand, p)
    assert 100 / 255 <= t < 170 / 255
    assert 0.3 <= t <= 0.7
    flat = np.full_like(score, 120)
    assert stages.soil_threshold(flat, cand, p) == 0.5
    assert stages.soil_threshold(score, cand, ColourParams(soil_threshold=0.5, adaptive=False)) == 0.5
    # scores are mapped over their range: ws*S + wv*V with wv < 0 spans [-1, 1]
    assert stages.score_range(ColourParams(score_weight_s=1.0, score_weight_v=-1.0)) == (-1.0, 1.0)
    # far-off Otsu is clamped
    score2 = np.where(np.arange(40)[None, :] < 20, 5, 20).astype(np.uint8).repeat(40, 0)
    assert stages.soil_threshold(score2, cand, p) == pytest.approx(0.3)


def _line(rows, cols, angle_deg, length, x0=None, y0=5, width=1):
    m = np.zeros((rows, cols), np.uint8)
    x0 = cols // 2 if x0 is None else x0
    t = math.radians(angle_deg)
    for k in range(width):  # a stalk `width` px wide
        x1 = int(round(x0 + k + length * math.sin(t)))
        y1 = int(round(y0 + length * math.cos(t)))
        cv2.line(m, (x0 + k, y0), (x1, y1), 255, 1)
    return m


@pytest.mark.parametrize("angle,kept", [(0, True), (3, True), (-4, True), (12, False), (-20, False),
                                        (90, False), (45, False)])
def test_vertical_lines_tilt_limits(angle, kept):
    m = _line(100, 100, angle, 60, x0=30 if angle < 60 else 10, width=2)
    out = stages.vertical_lines(m, 21, 5.0)
    frac = (out > 0).sum() / (m > 0).sum()
    if kept:
        assert frac > 0.9
    else:
        assert frac == 0.0


def test_vertical_lines_reject_random_texture():
    rng = np.random.default_rng(3)
    m = np.where(rng.random((200, 200)) < 0.6, 255, 0).astype(np.uint8)
    out = stages.vertical_lines(m, 21, 5.0)
    assert (out > 0).mean() < 0.003   # 0.6**21 ~ 2e-5 per run start and kernel, 21 px per run


def test_vertical_lines_zero_tilt_keeps_only_vertical():
    assert (stages.vertical_lines(_line(100, 100, 0, 60), 21, 0.0) > 0).sum() == 61
    assert (stages.vertical_lines(_line(100, 100, 4, 60), 21, 0.0) > 0).sum() == 0


@pytest.mark.parametrize("run,kept", [(20, 0), (21, 21), (40, 40)])
def test_vertical_lines_length_limit_exact(run, kept):
    m = np.zeros((60, 10), np.uint8)
    m[5 : 5 + run, 4] = 255
    assert (stages.vertical_lines(m, 21, 5.0) > 0).sum() == kept


def test_vertical_lines_does_not_mutate_and_rejects_bad_length():
    m = _line(50, 50, 0, 30)
    before = m.copy()
    stages.vertical_lines(m, 10, 5.0)
    assert (m == before).all()
    with pytest.raises(ValueError, match="length_px"):
        stages.vertical_lines(m, 0, 5.0)
    with pytest.raises(ValueError, match="binary"):
        stages.vertical_lines(m.astype(np.float32), 10, 5.0)


def test_banded_lengths_per_row():
    m = np.zeros((60, 4), np.uint8)
    m[0:15, 0] = 255   # 15-row run in the top band (limit 11) -> kept
    m[35:50, 1] = 255  # 15-row run in the bottom band (limit 21) -> dropped
    limits = np.r_[np.full(30, 11), np.full(30, 21)]
    out = stages.banded_vertical_lines(m, limits, 0.0)
    assert (out[:, 0] > 0).sum() == 15
    assert (out[:, 1] > 0).sum() == 0


def test_length_limits_grow_toward_the_camera():
    cam = CameraModel(height_m=1.4, pitch_deg=30, hfov_deg=70, width=640, height=480)
    lim = stages.length_limits_px(cam, 240, 320, LineParams(min_length_px=12, min_height_m=0.25,
                                                            max_length_px=200, bands=4))
    assert lim.shape == (240,)
    assert (np.diff(lim) >= 0).all()          # nearer rows (lower in the image) need longer stalks
    assert lim[0] == 6                         # pixel minimum (12 input px at half size)
    # bottom band: 0.25 m at the band's farthest row, in working pixels
    r = int(np.flatnonzero(lim == lim[-1])[0])
    x, y = cam.pixel_to_ground((r + 0.5) * 2 - 0.5, 319.5)
    expect = cam.apparent_height_px(0.25, float(np.hypot(x - cam.forward_m, y))) / 2
    assert abs(lim[-1] - expect) <= 1.0
    off = stages.length_limits_px(cam, 240, 320, LineParams(min_length_px=12, min_height_m=0.0))
    assert (off == 6).all()


def test_stand_region_keeps_stalk_anchored_regions_and_closes_gaps():
    colour = np.zeros((100, 100), np.uint8)
    colour[20:80, 20:80:4] = 255   # stand: stalks 4 px apart
    colour[5:15, 20:80] = 255      # its canopy, touching the stalks' tops through the join
    colour[90:98, 5:40] = 255      # a straw patch: crop-coloured but no stalks
    stalks = np.zeros_like(colour)
    stalks[20:80, 20:80:4] = 255
    # the stalk-density cut off: this is about seeds, joins and closings (its own test below)
    p = RegionParams(join_width_px=7, join_height_px=7, min_seed_fraction=0.05, close_width_px=5,
                     close_height_px=5, min_area_fraction=0.01, min_stalk_density=0.0)
    out = stages.stand_region(colour, stalks, p)
    assert (out[20:80, 20:77] > 0).all()
    assert (out[5:15, 20:80] > 0).all()
    assert (out[88:, :] == 0).all()
    # without stalk evidence nothing is standing crop
    assert (stages.stand_region(colour, np.zeros_like(colour), p) == 0).all()


def test_bgr_to_work_box_average_and_no_upsample():
    img = np.zeros((8, 16, 3), np.uint8)
    img[:, ::2] = 200
    w = stages.bgr_to_work(img, 4)
    assert w.shape == (2, 4, 3)
    assert (w == 100).all()
    same = stages.bgr_to_work(img, 64)
    assert same.shape == img.shape and same is not img


def test_work_to_input_matches_source_index():
    rng = np.random.default_rng(1)
    m = (rng.random((30, 40)) > 0.5).astype(np.uint8) * 255
    up = stages.work_to_input(m, 77, 101)
    r, c = stages.source_index(30, 77), stages.source_index(40, 101)
    assert (up == m[r][:, c]).all()


def test_colour_mask_separates_wheat_from_soil_and_green():
    img = np.zeros((40, 60, 3), np.uint8)
    img[:, :20] = (60, 175, 220)    # ripe wheat
    img[:, 20:40] = (95, 125, 160)  # soil
    img[:, 40:] = (40, 160, 60)     # weed green
    hsv = cv2.cvtColor(img, cv2.COLOR_BGR2HSV_FULL)
    out, t = stages.colour_mask(hsv, ColourParams())
    assert (out[:, :20] == 255).all()
    assert (out[:, 20:] == 0).all()
    seen = []
    stages.colour_mask(hsv, ColourParams(), debug=lambda n, im: seen.append(n))
    assert seen == ["hue_wedge", "colour_candidates", "colour_mask"]


def test_second_direction_adds_bright_saturated_crop():
    # shaded wheat (dark, saturated), sunlit wheat (bright, saturated), pale soil
    img = np.zeros((30, 90, 3), np.uint8)
    img[:, :30] = (40, 70, 90)      # S 0.56, V 0.35
    img[:, 30:60] = (90, 190, 235)  # S 0.62, V 0.92
    img[:, 60:] = (110, 140, 170)   # S 0.35, V 0.67
    hsv = cv2.cvtColor(img, cv2.COLOR_BGR2HSV_FULL)
    one = ColourParams(adaptive=False, second_direction=False)
    both = ColourParams(adaptive=False, second_direction=True, second_direction_deg=0.0, second_threshold=0.45)
    m1, _ = stages.colour_mask(hsv, one)
    m2, _ = stages.colour_mask(hsv, both)
    assert (m1[:, :30] == 255).all() and (m1[:, 30:] == 0).all()     # S - V > 0: only the shaded
    assert (m2[:, :60] == 255).all() and (m2[:, 60:] == 0).all()     # + S > 0.45: the sunlit too


def test_vertical_texture_vertical_vs_horizontal_stripes():
    v = np.zeros((40, 40), np.uint8)
    v[:, ::4] = 200                    # vertical stripes
    h = v.T.copy()                     # horizontal stripes
    p = ColourParams(texture_ratio=2.0, texture_min=4.0, texture_length_px=9)
    assert (stages.vertical_texture(v, p)[5:-5, 5:-5] == 255).mean() > 0.9
    assert (stages.vertical_texture(h, p) == 0).all()
    assert (stages.vertical_texture(np.full((40, 40), 90, np.uint8), p) == 0).all()


def test_bridging_gaps_along_a_stalk():
    m = np.zeros((60, 5), np.uint8)
    m[5:55, 2] = 255
    m[20, 2] = m[35, 2] = 0                       # two one-pixel breaks (noise)
    limits = np.full(60, 21)
    assert (stages.banded_vertical_lines(m, limits, 0.0, gap_px=0) > 0).sum() == 0
    out = stages.banded_vertical_lines(m, limits, 0.0, gap_px=1)
    assert (out > 0).sum() == 48                   # the stalk, without inventing the gaps
    assert (out[20, 2] == 0) and (out[35, 2] == 0)


def test_stand_foot_bound_and_margin():
    colour = np.zeros((80, 40), np.uint8)
    colour[10:80, 10:30] = 255          # a stand whose lowest 30 rows carry no full-length stalk
    stalks = np.zeros_like(colour)
    stalks[10:50, 10:30:2] = 255
    # the stalk-density cut off: this is about the foot bound alone
    p = RegionParams(join_width_px=0, join_height_px=0, min_seed_fraction=0.05, foot_width_px=0,
                     close_width_px=0, close_height_px=0, min_area_fraction=0.0, min_stalk_density=0.0)
    out = stages.stand_region(colour, stalks, p)
    rows = np.flatnonzero(out[:, 20])
    assert rows.min() == 10 and 48 <= rows.max() <= 51      # cut at the lowest stalk
    lim = np.full(80, 20)
    out2 = stages.stand_region(colour, stalks, replace(p, foot_margin=1.0), limits_px=lim)
    rows2 = np.flatnonzero(out2[:, 20])
    assert 67 <= rows2.max() <= 71                            # + 1.0 x the 20-row minimum length


def test_texture_seeds_drop_a_uniform_blob_keep_a_striped_stand():
    from wheatnav.camera import CameraModel
    from wheatnav.vision import load_profile, observe
    from wheatnav.vision.observe import with_profile_overrides

    cam = CameraModel(height_m=1.4, pitch_deg=30.0, hfov_deg=70.0, width=320, height=240)
    img = np.full((240, 320, 3), (120, 150, 180), np.uint8)        # pale soil
    img[40:200, 20:140] = (40, 80, 110)                             # a uniform dark blob (a shadow)
    stripes = np.where((np.arange(180, 300) % 3) < 2, 1.0, 0.5)[None, :, None]
    img[40:200, 180:300] = (np.array([40, 80, 110])[None, None, :] * stripes).astype(np.uint8)
    # without either texture cue (the shadow test of the default profile switched off)
    base = with_profile_overrides(load_profile(), lines={"min_contrast": 0.0})
    tex = with_profile_overrides(base, lines={"texture_ratio": 2.0})
    m0 = observe(img, cam, base).mask
    m1 = observe(img, cam, tex).mask
    m2 = observe(img, cam, load_profile()).mask                     # the default's shadow test
    assert (m0[60:180, 40:120] > 0).mean() > 0.9                    # without: the blob is "crop"
    assert (m1[60:180, 40:120] > 0).mean() < 0.05                   # with: dropped
    assert (m1[60:180, 200:280] > 0).mean() > 0.9                   # the striped stand stays
    assert (m2[60:180, 40:120] > 0).mean() < 0.05
    assert (m2[60:180, 200:280] > 0).mean() > 0.9


def test_line_segments_of_a_stalk_mask():
    m = np.zeros((50, 30), np.uint8)
    m[5:45, 4] = 255                      # a vertical stalk
    m[10:30, 20] = 255
    m[30:40, 21] = 255                    # a stalk leaning right (8-connected)
    m[48, 10] = 255                       # a speck, shorter than min_length_px
    segs = stages.line_segments(m, min_length_px=3)
    assert segs.shape == (2, 4) and segs.dtype == np.float32
    segs = segs[np.argsort(segs[:, 0])]
    assert segs[0].tolist() == [4.0, 5.0, 4.0, 44.0]
    assert segs[1].tolist() == [20.0, 10.0, 21.0, 39.0]


def _two_crops(left_bgr, right_bgr):
    img = np.zeros((24, 40, 3), np.uint8)
    img[:, :20] = left_bgr
    img[:, 20:] = right_bgr
    return img


def test_greener_population_is_dropped_beside_ripe_wheat():
    # golden (hue 30 deg, g/(r+g) 0.38) beside olive unripe (hue 41.5 deg, g/(r+g) 0.44)
    img = _two_crops((50, 130, 210), (60, 150, 190))
    hsv = cv2.cvtColor(img, cv2.COLOR_BGR2HSV_FULL)
    p = ColourParams(adaptive=False)
    off, _ = stages.colour_mask(hsv, replace(p, greener_hue_gap_deg=0.0), bgr=img)
    assert (off == 255).all()                       # both pass the cut planes
    on, _ = stages.colour_mask(hsv, p, bgr=img)
    assert (on[:, :20] == 255).all() and (on[:, 20:] == 0).all()
    # the same olive at 46 deg, against the wedge's upper plane (50 deg): a cut-off tail, kept
    img2 = _two_crops((50, 130, 210), (60, 160, 190))
    on2, _ = stages.colour_mask(cv2.cvtColor(img2, cv2.COLOR_BGR2HSV_FULL), p, bgr=img2)
    assert (on2 == 255).all()
    assert stages.green_chromaticity((50, 130, 210)) == pytest.approx(130 / 340)
    assert stages.green_chromaticity((0, 0, 0)) == 0.5


def test_one_yellower_population_is_kept():
    # all the wheat drawn yellower (hue 47 deg): one population, nothing is dropped
    img = _two_crops((60, 175, 215), (60, 175, 215))
    hsv = cv2.cvtColor(img, cv2.COLOR_BGR2HSV_FULL)
    on, _ = stages.colour_mask(hsv, ColourParams(adaptive=False), bgr=img)
    assert (on == 255).all()


def test_hue_split_without_greener_chromaticity_keeps_both():
    # hue 30 vs 36 deg with the same g/(r+g) = 0.375 (lit differently, not greener)
    img = _two_crops((40, 120, 200), (0, 120, 200))
    hsv = cv2.cvtColor(img, cv2.COLOR_BGR2HSV_FULL)
    p = ColourParams(adaptive=False)
    hist = cv2.calcHist([hsv[..., 0]], [0], None, [256], [0, 256])
    assert stages.greener_hue_cut(hist, p) is not None     # the hues do split
    on, _ = stages.colour_mask(hsv, p, bgr=img)
    assert (on == 255).all()
    assert stages.greener_hue_cut(hist, replace(p, greener_hue_gap_deg=10.0)) is None


def _hsv_bgr(hue_deg, s, v):
    px = np.array([[[round(hue_deg * 256 / 360), round(s * 255), round(v * 255)]]], np.uint8)
    return tuple(int(x) for x in cv2.cvtColor(px, cv2.COLOR_HSV2BGR_FULL)[0, 0])


def test_near_band_of_bare_ground_does_not_split_the_ground():
    # far half: crop (S - V = +0.15) beside soil (-0.1); near half: lit soil (-0.42) and a
    # shadow on it (-0.2); no crop there
    img = np.zeros((40, 60, 3), np.uint8)
    img[:20, :30] = _hsv_bgr(34, 0.6, 0.45)
    img[:20, 30:] = _hsv_bgr(34, 0.3, 0.4)
    img[20:, :30] = _hsv_bgr(34, 0.28, 0.7)
    img[20:, 30:] = _hsv_bgr(34, 0.28, 0.48)
    hsv = cv2.cvtColor(img, cv2.COLOR_BGR2HSV_FULL)
    p = ColourParams(second_direction=False, greener_hue_gap_deg=0.0, threshold_bands=2, blur_px=0)
    off, _ = stages.colour_mask(hsv, replace(p, band_drop_max=-1.0))
    assert (off[20:, 30:] == 255).all()           # the near band's own Otsu takes the shadow
    on, _ = stages.colour_mask(hsv, replace(p, band_drop_max=0.05))
    assert (on[:20, :30] == 255).all() and (on[:20, 30:] == 0).all()
    assert (on[20:] == 0).all()


# ----------------------------------------------------------------------------- green plants
def test_green_plants_are_the_hues_beyond_the_wedge_on_the_kept_shade_side():
    # 5x5 patches: wheat 40 deg, yellow-green 70 deg, green 110 deg, a black green 110 deg
    # (below the shade plane a*S + V >= 0.3), cyan-blue 200 deg (S 0.6, V 0.6); and a single
    # green pixel in the wheat patch (noise, not a plant: the 3x3 opening removes it)
    px = [_hsv_bgr(40, 0.6, 0.6), _hsv_bgr(70, 0.6, 0.6), _hsv_bgr(110, 0.6, 0.6),
          _hsv_bgr(110, 0.1, 0.1), _hsv_bgr(200, 0.6, 0.6)]
    img = np.zeros((5, 25, 3), np.uint8)
    for i, c in enumerate(px):
        img[:, 5 * i : 5 * i + 5] = c
    img[2, 2] = px[2]
    hsv = cv2.cvtColor(img, cv2.COLOR_BGR2HSV_FULL)
    p = ColourParams(blur_px=0, green_max_deg=150.0)
    per_patch = lambda m: [int(np.count_nonzero(m[:, 5 * i : 5 * i + 5])) for i in range(5)]  # noqa: E731
    assert per_patch(stages.green_plants(hsv, p)) == [0, 25, 25, 0, 0]
    assert per_patch(stages.green_plants(hsv, replace(p, green_max_deg=90.0))) == [0, 25, 0, 0, 0]
    assert stages.green_plants(hsv, replace(p, green_max_deg=0.0)) is None
    before = hsv.copy()
    stages.green_plants(hsv, replace(p, blur_px=3))
    assert np.array_equal(hsv, before)


def test_drop_green_removes_exactly_the_green_pixels():
    region = np.zeros((6, 8), np.uint8)
    region[1:5, 1:7] = 255
    green = np.zeros_like(region)
    green[2:4, 3] = 255
    green[0, 0] = 255                      # outside the region: nothing to remove
    out = stages.drop_green(region, green)
    assert np.count_nonzero(out) == 24 - 2 and not out[2:4, 3].any()
    assert stages.drop_green(region, None) is region
    with pytest.raises(ValueError, match="differ in shape"):
        stages.drop_green(region, green[:5])


def test_the_stand_is_not_closed_across_a_green_plant():
    # a 4-px (2 working px) green (unripe) plant among the stalks of a stand: the final
    # closing of the stand region would fill it; the green plant stays out of the mask
    from vision_scenes import stand_image

    from wheatnav.vision.observe import observe
    from wheatnav.vision.profile import load_profile
    cam = CameraModel(width=640, height=480)
    img, gt = stand_image(cam, [(0.5, 12.0, -6.0, 0.3, 0.95)], seed=3, straw=False, stubble=False)
    rows = np.flatnonzero(gt[:, 420] > 0)
    assert rows.size > 100
    plant = (slice(rows[0] + 20, rows[-1] - 20), slice(420, 424))
    img[plant] = _hsv_bgr(80, 0.6, 0.55)
    prof = load_profile(None)
    on = observe(img, cam, replace(prof, colour=replace(prof.colour, green_max_deg=150.0,
                                                        crop_green_margin_deg=0.0))).mask
    # (with the green-among-crop test of the default profile off too: it drops the plant as well)
    off = observe(img, cam, replace(prof, colour=replace(prof.colour, green_max_deg=0.0,
                                                         crop_green_margin_deg=0.0))).mask
    assert (off[plant] == 255).mean() > 0.95           # filled by the closing without the test
    assert (on[plant] == 0).mean() > 0.95
    # nothing else changes but the plant's blurred fringe (3x3 working pixels = 6 input px)
    diff_cols = np.flatnonzero((on != off).any(axis=0))
    assert diff_cols.min() >= 420 - 6 and diff_cols.max() <= 423 + 6


# ----------------------------------------------------------------------------- greener split test
def _split_image(upper_cols):
    # 16 x 24 mask, all crop-coloured; hue code 26 (36.6 deg) or 30 (42.2 deg) per column
    hue = np.full((16, 24), 26, np.uint8)
    hue[:, upper_cols] = 30
    return hue, np.full((16, 24), 255, np.uint8)


def test_greener_split_stats_patch_against_interleaved_population():
    p = ColourParams(greener_mixing_px=3)
    bgr = np.zeros((16, 24, 3), np.uint8)
    bgr[..., 2] = 200
    # a patch: the right 8 columns, uniformly greener -> separation inf, little mixing
    hue, mask = _split_image(slice(16, 24))
    bgr[:, :16, 1] = 120
    bgr[:, 16:, 1] = 150
    sep, mix = stages.greener_split_stats(hue, bgr, mask, 0, 16, 26, p)
    assert sep == math.inf
    # only the patch's first column sees lower pixels (1 of 3 columns of its 3x3 box)
    assert mix == pytest.approx((1 / 3) / 8)
    # the same pixels interleaved column by column: every upper pixel's 3x3 box holds 2
    # lower columns of 3 (the last column reflects onto a lower one)
    hue, mask = _split_image(slice(1, 24, 2))
    sep, mix = stages.greener_split_stats(hue, bgr, mask, 0, 16, 26, p)
    assert mix == pytest.approx(2 / 3)
    # chromaticity overlapping within the classes: separation below 2 standard deviations
    rng = np.random.default_rng(0)
    bgr2 = bgr.copy()
    bgr2[..., 1] = rng.integers(120, 160, (16, 24))
    hue, mask = _split_image(slice(16, 24))
    sep, _ = stages.greener_split_stats(hue, bgr2, mask, 0, 16, 26, p)
    assert 0 <= sep < 2
    # an empty class
    assert stages.greener_split_stats(hue, bgr, np.zeros_like(mask), 0, 16, 26, p) == (0.0, 0.0)


def test_greener_cuts_keep_only_splits_the_check_accepts():
    # golden and olive halves: split without a check, not with a check that refuses it
    img = _two_crops((50, 130, 210), (60, 150, 190))
    hsv = cv2.cvtColor(img, cv2.COLOR_BGR2HSV_FULL)
    p = ColourParams(adaptive=False, greener_bands=1, greener_min_separation=0.0, greener_max_mixing=1.0)
    on = np.full(hsv.shape[:2], 255, np.uint8)
    hue = cv2.extractChannel(hsv, 0)
    stats = stages.greener_stats(hue, img, on, (0, hsv.shape[0]))
    assert stages.greener_cuts(stats, p)
    assert stages.greener_cuts(stats, p, lambda b, cut: False) == {}
    # the frame's own check: two uniform halves side by side are two populations
    strict = replace(p, greener_min_separation=2.0, greener_max_mixing=0.25)
    check = stages.greener_checker(hue, img, on, (0, hsv.shape[0]), strict)
    assert stages.greener_cuts(stats, strict, check) == stages.greener_cuts(stats, p)
    assert stages.greener_checker(hue, img, on, (0, hsv.shape[0]), p) is None
    # the same colours interleaved column by column: one population's lit and shaded faces
    img2 = img.copy()
    img2[:, 0::2], img2[:, 1::2] = (50, 130, 210), (60, 150, 190)
    hsv2 = cv2.cvtColor(img2, cv2.COLOR_BGR2HSV_FULL)
    hue2 = cv2.extractChannel(hsv2, 0)
    stats2 = stages.greener_stats(hue2, img2, on, (0, hsv.shape[0]))
    assert stages.greener_cuts(stats2, p)
    assert stages.greener_cuts(stats2, strict, stages.greener_checker(hue2, img2, on, (0, hsv.shape[0]), strict)) == {}


def test_default_colour_mask_keeps_one_population_interleaved_by_hue():
    # golden and olive columns alternating (the lit and shaded faces of one stand): the default
    # split test refuses to drop the upper hues; without it they would go
    img = _two_crops((50, 130, 210), (50, 130, 210))
    img[:, 1::2] = (60, 150, 190)
    hsv = cv2.cvtColor(img, cv2.COLOR_BGR2HSV_FULL)
    p = ColourParams(adaptive=False, blur_px=0)
    on, _ = stages.colour_mask(hsv, p, bgr=img)
    assert (on == 255).all()
    off, _ = stages.colour_mask(hsv, replace(p, greener_min_separation=0.0, greener_max_mixing=1.0), bgr=img)
    assert (off[:, 1::2] == 0).all() and (off[:, 0::2] == 255).all()


# ----------------------------------------------------------------------------- stalk density
def test_sparse_stalks_cut_drops_ground_far_from_stalks_and_keeps_thin_remnants():
    # a 40 x 100 region: a stand with a stalk in every 4th column (0, 4, .., 28), a stalk-free
    # shadow joined to it on the right, a thin remnant of two stalk columns (80, 81); a 21-px
    # square (0.21 x 100) must hold >= 20 % stalk pixels (88.2 of 441, i.e. >= 5 stalk columns
    # of 21 rows), the stalks themselves (+1 px) always stay
    region = np.full((40, 100), 255, np.uint8)
    stalks = np.zeros_like(region)
    stalks[:, 0:30:4] = 255
    stalks[:, 80:82] = 255
    p = RegionParams(min_stalk_density=0.2, density_window=0.21)
    out = stages.sparse_stalks_cut(region, stalks, p)
    # inside the stand the gaps between stalks stay (column 14: stalks 4..24 in its box, 6 columns)
    assert out[:, :26].all()
    # column 26 sees stalks 16, 20, 24, 28 only (4 columns) and is 2 px from a stalk: dropped
    assert not out[:, 26].any() and out[:, 27:30].all()
    assert not out[:, 30:79].any()                        # the shadow
    assert out[:, 79:83].all() and not out[:, 83:].any()  # the remnant's stalks, widened by 1 px
    assert stages.sparse_stalks_cut(region, stalks, RegionParams(min_stalk_density=0.0)) is region
    before = region.copy()
    stages.sparse_stalks_cut(region, stalks, p)
    assert np.array_equal(region, before)
