import math

import numpy as np
import pytest
from vision_scenes import box_mask, iou, stand_image

from wheatnav.camera import CameraModel
from wheatnav.vision import STAGE_NAMES, load_profile, observation_from_mask, observe
from wheatnav.vision.observe import column_extents, fit_edge

CAM = CameraModel(height_m=1.4, pitch_deg=30.0, hfov_deg=70.0, width=640, height=480)


def test_observe_synthetic_stand_iou_and_rejects_straw_stubble():
    boxes = [(0.5, 12.0, -6.0, -0.5, 0.95)]
    img, gt = stand_image(CAM, boxes)
    obs = observe(img, CAM)
    assert obs.mask.shape == (480, 640) and obs.mask.dtype == np.uint8
    assert set(np.unique(obs.mask)) <= {0, 255}
    assert iou(obs.mask, gt) > 0.95
    # straw (horizontal streaks) and stubble (short ticks) on the left are not crop
    assert (obs.mask[480 - 90 :, : 640 // 3] == 0).all()
    assert obs.crop_seen and obs.centroid_x > 0.3
    assert obs.steering_error == pytest.approx(obs.centroid_x)


def test_observe_does_not_mutate_input_and_hook_gets_every_stage():
    img, _ = stand_image(CAM, [(0.5, 12.0, -6.0, -0.5, 0.95)])
    before = img.copy()
    seen = []
    observe(img, CAM, debug=lambda name, im: seen.append((name, im.shape, im.dtype)))
    assert (img == before).all()
    assert [s[0] for s in seen] == list(STAGE_NAMES)
    assert seen[-1][1] == (480, 640)


def test_observe_is_deterministic():
    img, _ = stand_image(CAM, [(0.5, 12.0, -6.0, -0.5, 0.95)])
    a, b = observe(img, CAM), observe(img, CAM)
    assert (a.mask == b.mask).all() and a.to_json() == b.to_json()


def test_no_crop_gives_values_not_exceptions():
    img, _ = stand_image(CAM, [], straw=False, stubble=False)
    obs = observe(img, CAM)
    assert not obs.crop_seen
    assert obs.crop_fraction < 0.005
    assert obs.centroid_x is None or not obs.crop_seen
    assert obs.steering_error == 0.0
    assert obs.crop_distance_m is None and obs.edge_offset_m is None
    assert obs.end_of_field is False


@pytest.mark.parametrize("bad,match", [
    (np.zeros((10, 10), np.uint8), "shape"),
    (np.zeros((10, 10, 3), np.float32), "dtype"),
    (np.zeros((1, 10, 3), np.uint8), "too small"),
    ("not an image", "numpy array"),
])
def test_observe_bad_input_names_it(bad, match):
    with pytest.raises(ValueError, match=match):
        observe(bad, CAM)


def test_column_extents_exact():
    m = np.zeros((10, 5), np.uint8)
    m[2:7, 1] = 255
    m[9, 3] = 255
    m[0, 4] = 255
    m[5, 4] = 255
    top, bot = column_extents(m)
    assert top.tolist() == [-1, 2, -1, 9, 0]
    assert bot.tolist() == [-1, 6, -1, 9, 5]
    assert top.dtype == np.int16


def test_measurements_of_exact_box_mask():
    # a crop block 2.0 m ahead of the camera, its left face 0.6 m right of the camera
    cam = CAM
    fx = cam.forward_m
    gt = box_mask(cam, [(fx + 2.0, fx + 30.0, -8.0, -0.6, 0.95)])
    obs = observation_from_mask(gt, cam)
    assert obs.crop_seen
    assert obs.edge_offset_m == pytest.approx(-0.6, abs=0.06)
    assert obs.edge_angle_deg == pytest.approx(0.0, abs=2.0)
    assert obs.end_of_field is False
    # extents agree with the mask
    cols = np.flatnonzero(gt.any(axis=0))
    c = cols[len(cols) // 2]
    assert obs.top_rows[c] == np.flatnonzero(gt[:, c])[0]
    assert obs.bottom_rows[c] == np.flatnonzero(gt[:, c])[-1]
    # centroid of the mask
    cx = np.nonzero(gt)[1].mean()
    assert obs.centroid_x == pytest.approx((cx - 319.5) / 319.5, abs=1e-6)


def test_crop_distance_straight_ahead_from_the_foot():
    cam = CAM
    fx = cam.forward_m
    gt = box_mask(cam, [(fx + 3.0, fx + 30.0, -3.0, 3.0, 0.95)])
    obs = observation_from_mask(gt, cam)
    assert obs.crop_distance_m == pytest.approx(3.0, abs=0.08)
    assert obs.apparent_height_px > cam.apparent_height_px(0.95, 3.0) - 3


@pytest.mark.parametrize("end_m,expected", [(0.9, True), (1.3, True), (2.2, False), (6.0, False)])
def test_end_of_field_from_the_edge_run(end_m, expected):
    cam = CAM
    fx = cam.forward_m
    # crop on the right ends end_m ahead of the camera; a neighbour field 2 m beyond the gap
    gt = box_mask(cam, [(fx - 2.0, fx + end_m, -8.0, -0.5, 0.95), (fx + end_m + 2.0, fx + 40, -8, 8, 0.95)])
    obs = observation_from_mask(gt, cam)
    assert obs.end_of_field is expected
    # the corner of a far stand end is nearly in line with the edge on the ground: looser far away
    assert obs.edge_end_m == pytest.approx(end_m, abs=0.25 if end_m < 1.5 else 0.35 * end_m)


def test_fit_edge_angle():
    cam = CAM
    fx = cam.forward_m
    # an edge turned 10 deg CCW: the block is a rotated rectangle, approximated by thin boxes
    ang = math.radians(10)
    boxes = []
    for x in np.arange(0.5, 12, 0.1):
        yl = -0.7 + math.tan(ang) * x
        boxes.append((fx + x, fx + x + 0.1, yl - 8, yl, 0.95))
    gt = box_mask(cam, boxes)
    e = fit_edge(gt, cam)
    assert e is not None
    off, a, _far, corner = e
    assert not corner
    assert a == pytest.approx(10.0, abs=2.0)
    assert off == pytest.approx(-0.7, abs=0.1)


def test_default_profile_is_the_embedded_one():
    assert load_profile(None) == load_profile("default")


def test_end_of_field_without_edge_when_only_a_far_field_is_in_view():
    cam = CAM
    fx = cam.forward_m
    # the stand beside us has ended behind the image bottom; a neighbour field 3 m ahead
    far = box_mask(cam, [(fx + 3.0, fx + 40.0, -8.0, 8.0, 0.95)])
    obs = observation_from_mask(far, cam)
    assert obs.edge_end_m is None and obs.end_of_field is True
    # the same with the stand still beside us on the right: no end
    near = box_mask(cam, [(fx - 2.0, fx + 30.0, -8.0, -0.5, 0.95), (fx + 31.0, fx + 40.0, -8.0, 8.0, 0.95)])
    assert observation_from_mask(near, cam).end_of_field is False
