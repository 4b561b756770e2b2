"""An edge far left of the camera's foot: the crop's top, read from the mask (`edge.top_view_far`).

When a run starts with the bar 0.2-0.7 m inside the crop (a turn under slip, an early end), the
camera looks down on the stand and vision's edge is the stand's top, projected H / (H - h) =
2-3.5 x as far out. Beyond ``edge.top_view_band_m`` the navigator used to keep that raw offset
(for straw lying on the ground); now it divides it too when the mask shows crop between the
camera's foot and the boundary seen. Same ray-cast crop block as tests/nav/test_edge_view.py.
OFF in the packaged config (docs/navigation.md, session 7): these tests switch it on.
"""

import numpy as np
import pytest
from test_edge_view import CAM, _at_bar, _block_mask, _nav

from wheatnav.interfaces import ActuatorState, Odometry
from wheatnav.nav.navigator import NavState
from wheatnav.vision.observe import observation_from_mask

ON = {"edge.top_view_far": True}


def _on(**overrides):
    return _nav(**{**ON, **overrides})


def _measure(nav, mask):
    obs = observation_from_mask(mask, CAM)
    assert obs.edge_offset_m is not None
    raw = _at_bar(obs.edge_offset_m, obs.edge_angle_deg)
    off, ang = nav.edge_measurement(obs)
    return raw, _at_bar(off, ang)


@pytest.mark.parametrize("crop_h", [0.7, 0.85])
@pytest.mark.parametrize("edge_y", [0.2, 0.3, 0.5, 0.7])
def test_far_edge_left_of_the_camera_is_the_crops_top(edge_y, crop_h):
    raw, fixed = _measure(_on(), _block_mask(edge_y, crop_h))
    assert raw >= 1.8 * edge_y  # vision over-reads it ~2-2.6 x
    # factor 2.0 (crop_height_m 0.7): exact for 0.7 m wheat, 26 % long at most for 0.85 m
    assert abs(fixed - edge_y) <= 0.3 * edge_y
    # never read farther than it is (the follower would overshoot it into the cut strip); too
    # near only slows the approach (top_view_far_height_m 0.9: 25 % near for 0.7 m wheat)
    assert fixed <= 1.05 * edge_y
    # switched off, the raw offset stays (the old behaviour beyond twice the band)
    _, off_raw = _measure(_nav(), _block_mask(edge_y, crop_h))
    assert off_raw == pytest.approx(raw)


def _ground_strip(lo_m, hi_m):
    rows, cols = np.mgrid[0:CAM.height, 0:CAM.width]
    gx, gy = CAM.pixel_to_ground(rows.ravel().astype(float), cols.ravel().astype(float))
    strip = (gx >= 1.4) & (gy >= lo_m) & (gy <= hi_m)
    return (strip.reshape(CAM.height, CAM.width) * 255).astype(np.uint8)


@pytest.mark.parametrize("lo,hi", [(0.2, 0.4), (0.25, 0.5), (0.3, 0.7)])
def test_a_heap_on_the_ground_beside_the_edge_keeps_its_offset(lo, hi):
    # The stand's edge 5 cm right of the camera (its foot is seen), a crop-coloured heap lying on
    # the ground 0.2-0.7 m left of it: stubble lies between, so it stays where the follower's
    # outlier gate finds it.
    mask = np.maximum(_block_mask(-0.05, 0.85), _ground_strip(lo, hi))
    raw, fixed = _measure(_on(), mask)
    assert raw > 2 * 0.1  # beyond the taper
    assert fixed == pytest.approx(raw)


def test_without_a_mask_the_taper_holds():
    obs = observation_from_mask(_block_mask(0.5, 0.7), CAM)
    bare = type("O", (), {"edge_offset_m": obs.edge_offset_m, "edge_angle_deg": obs.edge_angle_deg})()
    assert _on().edge_measurement(bare) == (obs.edge_offset_m, obs.edge_angle_deg)


def _follow_block(nav, edges_m, crop_h=0.7, steps=60):
    """Step ``nav`` at 20 Hz in FOLLOW with ray-cast frames of a stand whose edge lies
    ``edges_m[i % len]`` left of the camera (jitter: the crop's heads are ragged); returns the
    time the first line was locked (None: never)."""
    obs = [observation_from_mask(_block_mask(e, crop_h), CAM) for e in edges_m]
    cmd, t, locked = None, 0.0, None
    for i in range(steps):
        odo = None if cmd is None else Odometry(t, cmd.speed_mps, cmd.steering_deg)
        cmd = nav.step(t, obs[i % len(obs)], t, odo, ActuatorState.READY, None)
        if locked is None and nav.edge.line is not None:
            locked = t
        t += 0.05
    assert nav.state is NavState.FOLLOW
    return locked


def test_a_far_stand_reaching_the_cameras_foot_is_locked_beyond_the_plan_gate():
    # A run that starts with the bar ~1.1 m inside the crop (an early end before the turn, the
    # frame placed with it): the planned edge is where the bar is, the real one 1.1 m left, read
    # 2-2.4 m out; corrected (for 0.9 m wheat: this one is 0.7 m) ~0.65 m off the plan, beyond
    # localise.plan_gate_m. Its frames
    # jump about by 0.2 m (never a persistent line), yet its crop reaches the camera's foot: it
    # is this run's stand, locked after edge.hold_s of patience.
    edges = [1.0, 1.2]
    nav = _on()
    t_lock = _follow_block(nav, edges)
    assert t_lock is not None and t_lock <= nav.config.edge.hold_s + 0.5
    est = nav.edge.lateral_error_m(nav.pose)
    assert 0.5 <= est <= 1.0  # edge far left: the bar leaves crop, so steer to it
    # ... and the frame is off by as much: localisation may move it up to persistent_offset_m
    # (test_navigator_localise: a line marked off the plan moves the frame by as much)
    assert nav.edge.off_plan
    # the plan gate holds it back without the switch (the old behaviour: the planned edge followed)
    off = _on(**{"edge.top_view_over_plan": False})
    assert _follow_block(off, edges) is None


def test_a_steep_far_edge_is_a_corner_not_the_crops_top():
    # Within max_initial_angle_deg of the heading the far stand is this run's; steeper, it is a
    # corner's (taken, a 25 deg line was restarted on and followed out of the crop: 10 % slip).
    nav = _on()
    obs = observation_from_mask(_block_mask(0.5, 0.7), CAM)
    lim = nav.config.edge.max_initial_angle_deg

    def turned(a):
        return type(obs)(**{**obs.__dict__, "edge_angle_deg": a})

    assert nav._top_view_far_seen(turned(0.5 * lim))
    assert not nav._top_view_far_seen(turned(1.5 * lim))
    assert not nav._top_view_far_seen(turned(-1.5 * lim))


def test_the_turns_stop_reads_the_edge_without_the_far_correction():
    # `_align` gates stop frames by their offset from the bar's target (align_max_offset_m): read
    # without the far correction, a corner's stand 0.5 m left stays out of that gate.
    nav = _on()
    obs = observation_from_mask(_block_mask(0.5, 0.7), CAM)
    assert nav.edge_measurement(obs, far=False) == (obs.edge_offset_m, obs.edge_angle_deg)
    assert nav.edge_measurement(obs)[0] < 0.5 * obs.edge_offset_m


def test_off_in_the_packaged_config():
    nav = _nav()
    assert not nav.config.edge.top_view_far
    obs = observation_from_mask(_block_mask(0.5, 0.7), CAM)
    assert not nav._top_view_far_seen(obs)
    assert nav.edge_measurement(obs) == (obs.edge_offset_m, obs.edge_angle_deg)
