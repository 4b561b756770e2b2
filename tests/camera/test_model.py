import math

import numpy as np
import pytest

from wheatnav.camera import CameraModel, Pose2D


@pytest.mark.parametrize("h,d", [(0.9, 2.0), (1.1, 5.0), (0.8, 12.0)])
def test_apparent_height_level_camera_is_f_h_over_d(h, d):
    cam = CameraModel(height_m=1.5, pitch_deg=0.0, hfov_deg=60, width=640, height=480)
    expected = cam.focal_px * h / d
    assert abs(cam.apparent_height_px(h, d) - expected) < 1e-9
    # and through the projection of the actual segment
    r0, _ = cam.ground_to_pixel(d, 0.0)
    r1, _ = cam.world_to_pixel([d, 0.0, h])
    assert abs((r0 - r1) - expected) < 1.0


@pytest.mark.parametrize("pitch", [0.0, 15.0, 35.0])
def test_apparent_height_pitched_matches_projection(pitch):
    cam = CameraModel(height_m=1.2, pitch_deg=pitch)
    for d in (1.5, 3.0, 8.0):
        r0, _ = cam.world_to_pixel([d, 0.0, 0.0])
        r1, _ = cam.world_to_pixel([d, 0.0, 1.0])
        assert abs(cam.apparent_height_px(1.0, d) - (r0 - r1)) < 1e-6


@pytest.mark.parametrize("pose", [None, Pose2D(3.0, -2.0, 0.7), Pose2D(-10, 5, -2.5)])
def test_ground_pixel_ground_round_trip_within_1mm(pose):
    cam = CameraModel(height_m=1.1, pitch_deg=25.0, yaw_deg=5.0, hfov_deg=70, forward_m=0.4, left_m=-0.5)
    rows, cols = np.mgrid[cam.height // 2 : cam.height : 7, 0 : cam.width : 11].astype(float)
    x, y = cam.pixel_to_ground(rows, cols, pose)
    assert np.isfinite(x).all()
    r2, c2 = cam.ground_to_pixel(x, y, pose)
    x2, y2 = cam.pixel_to_ground(r2, c2, pose)
    assert np.nanmax(np.hypot(x2 - x, y2 - y)) < 1e-3
    assert np.max(np.abs(r2 - rows)) < 1e-6


def test_round_trip_with_distortion_within_1mm():
    base = CameraModel(height_m=1.0, pitch_deg=30.0)
    cam = CameraModel(height_m=1.0, pitch_deg=30.0, camera_matrix=tuple(base.K.ravel()),
                      dist_coeffs=(-0.2, 0.05, 0.001, -0.001, 0.0))
    pts = np.array([[2.0, 0.3], [3.5, -1.0], [1.8, 0.9]])
    r, c = cam.ground_to_pixel(pts[:, 0], pts[:, 1])
    x, y = cam.pixel_to_ground(r, c)
    assert np.max(np.hypot(x - pts[:, 0], y - pts[:, 1])) < 1e-3


def test_pixels_above_horizon_have_no_ground_point():
    cam = CameraModel(height_m=1.0, pitch_deg=10.0)
    hr = cam.horizon_row()
    x, _ = cam.pixel_to_ground(np.array([hr - 5.0, hr + 5.0]), np.array([320.0, 320.0]))
    assert math.isnan(x[0]) and x[1] > 0


def test_vehicle_frame_centre_pixel_straight_ahead():
    cam = CameraModel(height_m=1.0, pitch_deg=45.0, width=641, height=481)
    x, y = cam.pixel_to_ground(240.0, 320.0)
    assert abs(x - 1.0) < 1e-9 and abs(y) < 1e-9


def test_bad_parameters_name_the_key():
    with pytest.raises(ValueError, match="pitch_deg"):
        CameraModel(pitch_deg=120)
    with pytest.raises(ValueError, match="height_m"):
        CameraModel(height_m=-1)


def test_mount_offset_moves_the_optical_centre():
    cam = CameraModel(height_m=1.0, pitch_deg=45.0, width=641, height=481, forward_m=0.5, left_m=-0.3)
    x, y = cam.pixel_to_ground(240.0, 320.0, Pose2D(10.0, 20.0, math.pi / 2))
    # heading north: forward is +y, left is -x
    assert abs(x - 10.3) < 1e-9 and abs(y - 21.5) < 1e-9
