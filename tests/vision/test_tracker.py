from dataclasses import replace

import numpy as np
import pytest
from vision_scenes import box_mask

from wheatnav.camera import CameraModel
from wheatnav.vision import observation_from_mask
from wheatnav.vision.tracker import TrackerParams, VisionTracker

CAM = CameraModel(height_m=1.4, pitch_deg=30.0, hfov_deg=70.0, width=320, height=240)


def _obs(end=False, steer=0.2, edge=-0.5):
    o = observation_from_mask(box_mask(CAM, [(CAM.forward_m - 2, 30.0, -8.0, -0.5, 0.95)]), CAM)
    return replace(o, end_of_field=end, steering_error=steer, centroid_x=steer, edge_offset_m=edge,
                   edge_angle_deg=0.0)


def test_end_of_field_is_debounced_both_ways():
    t = VisionTracker(params=TrackerParams(alpha=1.0, end_frames=3))
    seq = [False, True, True, False, True, True, True, True, False, False, False]
    out = [t.fold(_obs(end=e)).end_of_field for e in seq]
    assert out == [False, False, False, False, False, False, True, True, True, True, False]


def test_steering_and_edge_are_smoothed():
    t = VisionTracker(params=TrackerParams(alpha=0.5, end_frames=1))
    assert t.fold(_obs(steer=0.4, edge=-0.4)).steering_error == pytest.approx(0.4)
    o = t.fold(_obs(steer=0.0, edge=-0.6))
    assert o.steering_error == pytest.approx(0.2)
    assert o.edge_offset_m == pytest.approx(-0.5)
    t.reset()
    assert t.fold(_obs(steer=-0.3)).steering_error == pytest.approx(-0.3)


def test_update_runs_observe_on_frames():
    img = np.zeros((240, 320, 3), np.uint8)
    t = VisionTracker()
    o = t.update(img, CAM)
    assert not o.crop_seen and o.steering_error == 0.0 and t.frames == 1


@pytest.mark.parametrize("kw", [{"alpha": 0.0}, {"alpha": 1.5}, {"end_frames": 0}])
def test_bad_tracker_params(kw):
    with pytest.raises(ValueError):
        TrackerParams(**kw)
