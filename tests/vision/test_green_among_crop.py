"""Green plants among the ripe crop (`stages.green_among_crop`): hand-built working images with
exact answers, and rendered unripe-patch frames against ranges."""

import math
from dataclasses import replace

import cv2
import numpy as np
import pytest

from wheatnav.vision import fast, stages
from wheatnav.vision.profile import ColourParams, load_profile

P = ColourParams()          # the default: crop_green_margin_deg 10, spread 2.5, noise 2, 7 rows, one decision per row


def _bgr(h_deg, s, v):
    px = np.array([[[round(h_deg * 256 / 360) % 256, round(s * 255), round(v * 255)]]], np.uint8)
    return cv2.cvtColor(px, cv2.COLOR_HSV2BGR_FULL)[0, 0]


def _stand(rows=48, cols=40, hue=35.0, seed=0):
    """A working image of a ripe stand: one colour per column (stalks are vertical), hue
    ``hue`` +- 2 deg, brightness 0.55-0.9, and its region (all of it)."""
    rng = np.random.default_rng(seed)
    img = np.zeros((rows, cols, 3), np.uint8)
    for c in range(cols):
        img[:, c] = _bgr(hue + rng.uniform(-2, 2), 0.55, rng.uniform(0.55, 0.9))
    return img, np.full((rows, cols), 255, np.uint8)


def _noisy(img, sigma, seed=1):
    rng = np.random.default_rng(seed)
    return np.clip(img + rng.normal(0.0, sigma, img.shape), 0, 255).astype(np.uint8)


def _both(img, region, params=P):
    ref = stages.green_among_crop(img, region, params)
    got = fast.green_among_crop(img, region, params)
    assert (ref is None) == (got is None)
    if ref is not None:
        assert np.array_equal(ref, got)
    return ref


def test_a_green_plant_among_ripe_stalks_is_found_exactly():
    img, region = _stand()
    img[:, 20:23] = _bgr(70.0, 0.55, 0.7)             # an unripe plant, 3 columns
    green = _both(img, region)
    want = np.zeros_like(region)
    want[:, 20:23] = 255
    assert np.array_equal(green, want)
    # only inside the region
    region[:24] = 0
    want[:24] = 0
    assert np.array_equal(_both(img, region), want)
    out = stages.drop_green(region, green)
    assert not out[:, 20:23].any() and out[24:, :20].all()


def test_the_decision_is_made_per_row_pair_on_its_centred_mean():
    # crop_green_group_rows 2: rows 2 i and 2 i + 1 share one mean (rows 2 i - 2 .. 2 i + 3,
    # `stages.green_rows` 6 for the default 7) and one decision: a plant on rows 0 .. n - 1 is
    # green on all its rows, in whole pairs, and on no pair whose window holds none of its rows
    # (from row n + 2 on)
    pairs, rows1 = replace(P, crop_green_group_rows=2), replace(P, crop_green_group_rows=1)
    # (groups of 2: opt-in; one decision per row is the default)
    assert P.crop_green_group_rows == 1 and stages.green_rows(rows1) == 7 and stages.green_rows(pairs) == 6
    split = 0
    for n in (25, 26, 27, 30):
        img, region = _stand()
        img[:n, 20:23] = _bgr(70.0, 0.55, 0.7)
        green = _both(img, region, pairs)
        assert np.array_equal(green[0::2], green[1::2]), n
        assert green[:n, 20:23].all() and not green[n + 2:].any(), n
        assert not green[:, :20].any() and not green[:, 23:].any(), n
        # one decision per row ends the plant inside a pair for some n
        per_row = _both(img, region, rows1)
        split += int(not np.array_equal(per_row[0::2], per_row[1::2]))
    assert split > 0
    # an odd last row takes the decision of the pair above it
    img, region = _stand(rows=47)
    img[:, 20:23] = _bgr(70.0, 0.55, 0.7)
    green = _both(img, region, pairs)
    assert green[:, 20:23].all() and not green[:, :20].any() and not green[:, 23:].any()
    # fewer rows than one group: nothing to judge
    img, region = _stand(rows=1)
    assert _both(img, region, pairs) is None


def test_off_empty_and_shape_errors():
    img, region = _stand()
    img[:, 20:23] = _bgr(70.0, 0.55, 0.7)
    assert _both(img, region, replace(P, crop_green_margin_deg=0.0)) is None
    assert _both(img, np.zeros_like(region)) is None
    with pytest.raises(ValueError, match="differ in shape"):
        stages.green_among_crop(img, region[:10], P)
    with pytest.raises(ValueError, match="differ in shape"):
        fast.green_among_crop(img, region[:10], P)


def test_ripe_crop_alone_is_kept_also_under_noise_and_other_hues():
    # no green plant: nothing is dropped, whatever the frame's hue (relative test) ...
    for hue in (25.0, 35.0, 48.0, 60.0):
        img, region = _stand(hue=hue, seed=2)
        assert _both(img, region) is None, hue
    # ... and sensor noise (sigma 6 per 8-bit channel of the working image: the evaluation's
    # noise12 after the 2x2 mean) drops almost nothing of it
    img, region = _stand(rows=96, cols=80, seed=3)
    green = _both(_noisy(img, 6.0), region)
    assert green is None or np.count_nonzero(green) < 0.003 * region.size


def test_the_plant_is_judged_against_the_frame_not_a_fixed_hue():
    # a frame drawn 15 deg yellower: the ripe crop at ~50 deg, the plant at 85 deg
    img, region = _stand(hue=50.0, seed=4)
    img[:, 10:12] = _bgr(85.0, 0.55, 0.7)
    want = np.zeros_like(region)
    want[:, 10:12] = 255
    assert np.array_equal(_both(img, region), want)
    # a hue 8 deg above the crop is within the margin (10 deg): kept
    img, region = _stand(hue=35.0, seed=4)
    img[:, 10:12] = _bgr(43.0, 0.55, 0.7)
    assert _both(img, region) is None


def test_dark_plants_need_a_colour_shift_above_the_noise_and_clipped_ones_are_kept():
    img, region = _stand(rows=96, cols=80, seed=5)
    img[:, 20:23] = _bgr(70.0, 0.55, 0.7)             # a sunlit plant
    img[:, 30:33] = _bgr(70.0, 0.5, 0.06)             # a plant in deep shade: max - min ~8
    img[:, 50:53] = _bgr(70.0, 0.55, 1.0)             # a clipped (V = 255) "green" stripe
    green = _both(img, region)
    # without noise the dark plant's hue is sure: dropped; the clipped stripe is not
    assert green[:, 20:23].all() and green[:, 30:33].all() and not green[:, 50:53].any()
    # with strong noise (sigma 12 in the working image, ~4.5 after the 7-row mean) the dark
    # plant's shift, (70 - 35 deg) / 60 deg times ~8, i.e. ~4.5, is about the noise, below
    # twice it: mostly kept, while the sunlit plant (shift ~44) is still dropped
    green = _both(_noisy(img, 12.0, seed=6), region)
    assert (green[:, 20:23] > 0).mean() > 0.95
    assert (green[:, 30:33] > 0).mean() < 0.3


def test_one_band_without_crop_is_judged_by_the_frames_crop():
    img, region = _stand(rows=24, cols=40, seed=7)
    img[:8, 5:8] = _bgr(72.0, 0.55, 0.7)
    # the top band (8 rows) holds only the plant and one ripe column on each side (40 px < 50):
    # a view into a patch, judged by the frame's crop
    region[:8, 9:] = 0
    region[:8, :4] = 0
    green = _both(img, region)
    # (the 7-row means carry the plant's hue 3 rows past its foot)
    assert green[:8, 5:8].all() and not green[11:].any() and not green[:, 8:].any() and not green[:, :5].any()


def test_crop_green_among_px_leaves_a_plant_in_front_of_the_stand_alone():
    # a weed at the foot of the stand's left face, soil left of it: it hides the face's foot,
    # so it is left to the other stages (taking it out would move the seen edge, see
    # stages.between_crop); a plant among the stalks is dropped
    img, region = _stand(cols=80, seed=8)
    region[:, :12] = 0
    img[:, 12:15] = _bgr(75.0, 0.55, 0.6)             # in front of the face (leftmost)
    img[:, 30:32] = _bgr(75.0, 0.55, 0.6)             # among the stalks
    among = replace(P, crop_green_among_px=8)
    green = _both(img, region, among)
    want = np.zeros_like(region)
    want[:, 30:32] = 255
    assert np.array_equal(green, want)
    # the default (0) drops both
    assert P.crop_green_among_px == 0
    anywhere = _both(img, region)
    assert anywhere[:, 12:15].all() and anywhere[:, 30:32].all()
    # a pixel needs ripe crop within crop_green_among_px on both sides: of a 12-column green
    # area only the middle columns (24..27) are within 8 px of crop on both sides
    wide = img.copy()
    wide[:, 20:32] = _bgr(75.0, 0.55, 0.6)
    want = np.zeros_like(region)
    want[:, 24:28] = 255
    assert np.array_equal(_both(wide, region, replace(P, crop_green_among_px=8)), want)
    assert _both(wide, region, replace(P, crop_green_among_px=4)) is None or \
        not _both(wide, region, replace(P, crop_green_among_px=4)).any()


def test_the_default_profile_keeps_a_green_plant_out_of_the_stand():
    # a 4-px (2 working px) green plant among the stalks: the stand's closing fills it; the
    # default profile (green_max_deg off) drops it by this test, and nothing else changes
    from vision_scenes import stand_image

    from wheatnav.camera import CameraModel
    from wheatnav.vision.observe import observe
    cam = CameraModel(width=640, height=480)
    img, gt = stand_image(cam, [(0.5, 12.0, -6.0, 0.3, 0.95)], seed=3, straw=False, stubble=False)
    rows = np.flatnonzero(gt[:, 420] > 0)
    plant = (slice(rows[0] + 20, rows[-1] - 20), slice(420, 424))
    img[plant] = _bgr(80, 0.6, 0.55)
    prof = load_profile(None)
    assert prof.colour.crop_green_margin_deg > 0 and prof.colour.green_max_deg == 0
    on = observe(img, cam, prof).mask
    off = observe(img, cam, replace(prof, colour=replace(prof.colour, crop_green_margin_deg=0.0))).mask
    assert (off[plant] == 255).mean() > 0.95
    assert (on[plant] == 0).mean() > 0.9
    diff_cols = np.flatnonzero((on != off).any(axis=0))
    assert diff_cols.min() >= 420 and diff_cols.max() <= 423


@pytest.fixture(scope="module")
def unripe_views():
    # an unripe patch (the evaluation set's preset) seen from 2-4 m around it
    from wheatnav.camera import Pose2D
    from wheatnav.sim.dataset import PRESETS
    from wheatnav.sim.render import Renderer
    from wheatnav.sim.scenario import load_scenario
    from wheatnav.sim.world import CLASS_NAMES, World

    scn = load_scenario(None, {"seed": 4242, **PRESETS["unripe"], "stubble.precut_fraction": 0.3,
                               "sun.time": "11:00", "field.length_m": 16.0, "field.width_m": 10.0})
    world = World.from_scenario(scn)
    ren, cam = Renderer(world, scn), scn.camera_model()
    uy, ux = np.argwhere(world.cls == CLASS_NAMES.index("unripe")).mean(axis=0)
    ux, uy = world.grid_to_world(uy, ux)
    out = []
    for k, ang in enumerate((0.5, 2.0, 3.5, 5.0)):
        cx, cy = float(ux) + 3.0 * math.cos(ang), float(uy) + 3.0 * math.sin(ang)
        hd = math.atan2(float(uy) - cy, float(ux) - cx)
        r = ren.render(Pose2D(cx, cy, hd), frame_index=k)
        out.append((r.image, r.mask, r.classes == CLASS_NAMES.index("unripe"), cam))
    return out


def test_rendered_unripe_patch_borders_are_rejected_without_losing_ripe_crop(unripe_views):
    from wheatnav.vision.evaluate import iou
    from wheatnav.vision.observe import observe
    prof = load_profile(None)
    off = replace(prof, colour=replace(prof.colour, crop_green_margin_deg=0.0))
    acc_on = acc_off = n = 0
    iou_on, iou_off = [], []
    for img, gt, unripe, cam in unripe_views:
        m_on, m_off = observe(img, cam, prof).mask, observe(img, cam, off).mask
        n += int(unripe.sum())
        acc_on += int((unripe & (m_on > 0)).sum())
        acc_off += int((unripe & (m_off > 0)).sum())
        iou_on.append(iou(m_on, gt))
        iou_off.append(iou(m_off, gt))
    assert n > 50_000
    assert acc_on <= 0.7 * acc_off                   # at least 30 % fewer unripe pixels kept
    assert 1 - acc_on / n >= 0.95
    assert np.mean(iou_on) >= np.mean(iou_off) - 0.002
