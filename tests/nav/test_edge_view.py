"""The edge vision sees when the camera looks down on the stand (top of the crop, not its foot).

A crop block is ray cast through the default camera (1.4 m high, 30 deg down, 0.5 m ahead of
the rear axle), starting at the cutter bar and bounded on the left by the cut/uncut edge. Its
mask goes through vision's own measurement (`observation_from_mask`); the navigator's
`edge_measurement` must give back the edge's true position at the bar.
"""

import math

import numpy as np
import pytest

from wheatnav.camera.model import CameraModel
from wheatnav.nav.config import load_nav_config
from wheatnav.nav.navigator import Navigator
from wheatnav.nav.planner import RectSpiralPlanner
from wheatnav.sim.vehicle import VehicleParams
from wheatnav.vision.observe import observation_from_mask

# the default scenario's camera, at half its resolution
CAM = CameraModel(height_m=1.4, pitch_deg=30.0, hfov_deg=70.0, width=640, height=480,
                  forward_m=0.5).scaled(320, 240)
BAR_X = 1.4  # the crop is cut at the bar: it starts there (rear-axle frame, metres)


def _block_mask(edge_y_m: float, crop_h_m: float, cam: CameraModel = CAM) -> np.ndarray:
    """Mask of a standing crop block x >= BAR_X, y <= edge_y_m (vehicle frame), 0.. crop_h_m high."""
    rows, cols = np.mgrid[0:cam.height, 0:cam.width]
    gx, gy = cam.pixel_to_ground(rows.ravel().astype(float), cols.ravel().astype(float))
    cx, cy, cz = cam.forward_m, cam.left_m, cam.height_m
    hit = np.zeros(gx.shape, bool)
    # points of each line of sight below the crop's top, from the top down to the ground
    for t in np.linspace(1.0 - crop_h_m / cz, 1.0, 120):
        x = cx + t * (gx - cx)
        y = cy + t * (gy - cy)
        hit |= (x >= BAR_X) & (x <= 30.0) & (y <= edge_y_m) & (y >= edge_y_m - 4.0)
    hit &= np.isfinite(gx)
    return (hit.reshape(cam.height, cam.width) * 255).astype(np.uint8)


def _nav(**overrides) -> Navigator:
    vp = VehicleParams()
    cfg = load_nav_config(None, overrides)
    planner = RectSpiralPlanner(6.0, 4.0, 2.0, vp, cfg.drive.overlap_m, cfg.turn.margin_m, cfg.turn.clearance_m)
    return Navigator(planner, vp, cfg, CAM)


def _at_bar(off_m: float, ang_deg: float) -> float:
    return off_m + (BAR_X - CAM.forward_m) * math.tan(math.radians(ang_deg))


@pytest.mark.parametrize("crop_h", [0.7, 0.85, 1.0])
@pytest.mark.parametrize("edge_y", [0.02, 0.04])
def test_edge_left_of_the_camera_is_the_crops_top_and_is_undone(edge_y, crop_h):
    # The camera looks down on the stand: its top, projected H / (H - h) = 2-3.5 x as far out
    # in the far rows (the near rows show the stand's front corner at the bar): vision's line
    # over-reads the edge by 1.5-2.4 x. The navigator's correction (factor 2.0 for the
    # default crop_height_m = 0.7) leaves at most half that error, and 10 mm.
    nav = _nav()
    obs = observation_from_mask(_block_mask(edge_y, crop_h), CAM)
    raw = _at_bar(obs.edge_offset_m, obs.edge_angle_deg)
    assert raw - edge_y >= 0.5 * edge_y
    assert obs.edge_offset_m <= nav.config.edge.top_view_band_m  # (beyond it, tapered off)
    off, ang = nav.edge_measurement(obs)
    fixed = _at_bar(off, ang)
    assert abs(fixed - edge_y) <= min(0.5 * (raw - edge_y), 0.01)


@pytest.mark.parametrize("crop_h", [0.7, 1.0])
def test_edge_right_of_the_camera_shows_its_foot_and_is_kept(crop_h):
    nav = _nav()
    obs = observation_from_mask(_block_mask(-0.05, crop_h), CAM)
    raw = _at_bar(obs.edge_offset_m, obs.edge_angle_deg)
    assert raw == pytest.approx(-0.05, abs=0.008)
    off, ang = nav.edge_measurement(obs)
    assert (off, ang) == (obs.edge_offset_m, obs.edge_angle_deg)


def test_no_correction_without_a_crop_height():
    nav = _nav(**{"edge.crop_height_m": 0.0})
    obs = observation_from_mask(_block_mask(0.05, 0.7), CAM)
    assert nav.edge_measurement(obs) == (obs.edge_offset_m, obs.edge_angle_deg)


def test_only_offsets_near_the_camera_foot_are_taken_for_the_crops_top():
    # A straw heap, a straw line or the gap's weeds lie on the ground: far left of the
    # camera's foot the raw offset is kept (the follower's outlier gate and the map's gate must
    # still see them far off); in between the correction tapers off, continuously.
    nav = _nav()
    k, band = nav._top_view_factor, nav.config.edge.top_view_band_m
    assert k == pytest.approx(2.0)
    obs = observation_from_mask(_block_mask(0.03, 0.85), CAM)

    def corrected(off):
        return nav.edge_measurement(type(obs)(**{**obs.__dict__, "edge_offset_m": off}))[0]

    assert corrected(band) == pytest.approx(band / k)
    assert corrected(band + 1e-6) == pytest.approx(band / k, abs=1e-5)
    assert corrected(2 * band - 1e-6) == pytest.approx(2 * band, abs=1e-5)
    assert corrected(1.5 * band) == pytest.approx(0.5 * (band / k + 2 * band))
    assert corrected(0.33) == 0.33  # the straw heap beside the edge in seed 3
    assert corrected(-0.5) == -0.5


@pytest.mark.parametrize("crop_h", [0.95, 1.1])
def test_edge_left_of_the_foot_line_reads_degrees_off_and_the_mount_check_says_so(crop_h):
    # The premise of edge_view_problem, through vision's own fit: within 0.05 m of the camera's
    # foot line the edge's angle is right; 0.1-0.15 m left of it (a 1.5 m bar on the default
    # mount), where the camera looks down on the stand, it is degrees off or gone.
    from wheatnav.nav.control import edge_view_problem

    for edge_y in (-0.1, 0.0, 0.05):
        obs = observation_from_mask(_block_mask(edge_y, crop_h), CAM)
        assert abs(obs.edge_angle_deg) < 0.5
    far = [observation_from_mask(_block_mask(e, crop_h), CAM) for e in (0.10, 0.15)]
    assert all(o.edge_angle_deg is None or abs(o.edge_angle_deg) > 2.5 for o in far)
    assert edge_view_problem(VehicleParams(), 0.0, 0.10) is None  # packaged mount: edge under the camera
    assert edge_view_problem(VehicleParams(cutter_width_m=1.0), 0.0, 0.10) is None  # right of it: the foot
    msg = edge_view_problem(VehicleParams(cutter_width_m=1.5), 0.0, 0.10)
    assert "0.15 m left of the camera's foot line" in msg and "camera left_m = 0.15 m" in msg
    assert edge_view_problem(VehicleParams(cutter_width_m=1.5), 0.15, 0.10) is None  # the advice holds
