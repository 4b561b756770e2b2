"""A run's first edge judged over travel (`[edge] first_lock_travel_m`): a corner patch's
border bends as the vehicle passes it, the run's edge stays put in the odometry frame.

Hand-built frames: the vehicle drives straight along +x (heading 0, rear axle at y = 0), the
bar's target puts the edge at y = +0.5 m (`VP`: bar centred, 1.2 m, overlap 0.1 m); each frame
"sees" the tangent of the boundary at the camera's foot point (0.5 m ahead), as vision's line
fit over the rows nearest the vehicle does.
"""

import math

import numpy as np
import pytest

from wheatnav.camera.model import Pose2D
from wheatnav.nav.config import EdgeConfig, load_nav_config
from wheatnav.nav.control import EdgeFollower, EdgeLine

VP_KW = dict(cutter_left_m=0.0)
STEP_M = 0.12  # travel per frame (0.6 m/s at 5 fps)
EDGE_Y = 0.5


def follower(**kw):
    from wheatnav.sim.vehicle import VehicleParams

    return EdgeFollower(VehicleParams(**VP_KW), EdgeConfig(**kw), overlap_m=0.10, camera_forward_m=0.5)


def patch_border(x_m):
    """A weed/unripe patch's border met right after a turn, as in 16 x 15 m seed 26's west runs:
    on target at first and +7.7 deg, bending to -11.5 deg over 1.5 m (radius ~4.6 m), then the
    run's straight edge again. Returns (lateral offset at x, m; angle, deg)."""
    s0, s1, a0, a1 = 0.0, 1.5, 7.7, -11.5
    if x_m >= s1:
        return EDGE_Y, 0.0
    s = max(x_m, s0)
    k = math.radians(a1 - a0) / (s1 - s0)  # curvature, 1/m
    th0 = math.radians(a0)
    # y(s) along the arc (small angles: integrate tan numerically)
    xs = np.linspace(s0, s, 200)
    y = EDGE_Y + float(np.trapezoid(np.tan(th0 + k * (xs - s0)), xs)) if s > s0 else EDGE_Y
    return y, math.degrees(th0 + k * (s - s0))


def drive(f, boundary, n_frames, noise=None):
    """Frames along +x; returns per frame (x, used, follower's lateral error at the bar vs the
    run's edge or None, steering with the run's edge as the fallback)."""
    fallback = EdgeLine(0.0, EDGE_Y, 0.0)
    out = []
    for i in range(n_frames):
        x = i * STEP_M
        pose = Pose2D(x, 0.0, 0.0)
        off, ang = boundary(x + 0.5)
        if noise is not None:
            off, ang = off + noise[i, 0], ang + noise[i, 1]
        used = f.measure(pose, off, ang, 0.2 * i)
        err = f.lateral_error_m(pose)
        steer = f.steer(pose, 0.2, 0.2 * i, fallback=fallback)
        out.append((x, used, err, steer))
    return out


def test_patch_border_is_followed_with_the_key_off():
    """The premise: with frame-to-frame gates only, the first lock on the patch's border is held
    around the bend (every step is under max_angle_change_deg) and the follower steers off."""
    res = drive(follower(first_lock_travel_m=0.0), patch_border, 30)
    assert res[0][1]  # locked at the first frame
    worst = max(abs(e) for _, _, e, _ in res if e is not None)
    assert worst > 0.08  # the held line at the bar 8+ cm beside the run's edge
    assert max(abs(d) for *_, d in res) > 2.0  # and it steers by it (deg)


@pytest.mark.parametrize("travel_m", [1.0, 1.5])
def test_patch_border_is_not_locked_with_the_key_on(travel_m):
    res = drive(follower(first_lock_travel_m=travel_m, first_lock_spread_deg=3.0), patch_border, 40)
    on_patch = [r for r in res if r[0] + 0.5 < 1.5]
    assert not any(used for _, used, _, _ in on_patch)  # never locked on the bend
    # meanwhile the planned edge (the fallback) is followed: the vehicle is on it
    assert max(abs(d) for *_, d in on_patch) < 0.05
    # the run's edge locks after travel_m of it, on the line (within 1 cm at the bar)
    locked = [r for r in res if r[1]]
    first_x = locked[0][0]
    assert 1.5 - 0.5 + travel_m - STEP_M <= first_x <= 1.5 - 0.5 + travel_m + 2 * STEP_M
    assert max(abs(e) for x, _, e, _ in res if x >= first_x) < 0.01


def test_straight_edge_with_noise_locks_after_the_travel_on_the_mean_line():
    rng = np.random.default_rng(5)
    noise = np.column_stack([rng.normal(0.0, 0.015, 40), rng.normal(0.0, 0.6, 40)])
    straight = lambda x: (EDGE_Y + 0.05, 0.0)  # noqa: E731  (5 cm off target: the bar too far right)
    f = follower(first_lock_travel_m=1.0, first_lock_spread_deg=3.0)
    res = drive(f, straight, 40, noise)
    locked = [r for r in res if r[1]]
    assert locked and locked[0][0] <= 1.0 + 3 * STEP_M  # at most a few frames' restart
    # the lock is the mean of the agreeing frames: nearer the truth than a single frame's noise
    assert abs(locked[0][2] - 0.05) < 0.015
    g = follower(first_lock_travel_m=0.0)
    assert drive(g, straight, 1, noise)[0][1]  # off: the first frame locks


def test_rejected_while_pending_counts_and_reset():
    f = follower(first_lock_travel_m=1.0)
    assert not f.measure(Pose2D(), 0.5, 0.0, 0.0)
    assert f.first_pending == 1 and f.line is None
    f.reset()
    assert f._first_cands == [] and f.first_pending == 1  # the count survives runs


def test_packaged_values():
    cfg = load_nav_config(None)
    assert cfg.edge.first_lock_travel_m == 0.0  # OFF: it delays every run's first lock (docs)
    assert cfg.edge.first_lock_spread_deg == 3.0
    assert cfg.edge.retrack_after_distrust is True  # ON


@pytest.mark.parametrize("on", [True, False])
def test_frame_localisation_resumes_after_a_distrust(on):
    """`edge.retrack_after_distrust`: a no-crop cue mid-run puts the planned edge in
    (`EdgeFollower.distrust`), which counts as nothing tracked (`_tracked_m` = -inf); vision's
    frames fused into it after distrust_s make it the tracked edge again, so [localise] goes on
    keeping the frame on the field (without: not for the rest of the run)."""
    from navhelpers import Bench

    from wheatnav.nav.control import line_in_vehicle

    b = Bench(20.0, 8.0, **{"edge.retrack_after_distrust": on}).to_follow()
    nav = b.nav
    for _ in range(40):
        b.step()  # 2 s on target
    nav.edge.distrust(nav.fallback_edge(), b.t)
    # the frame slips 12 cm sideways (gyroscope drift, side slip): pose, history and held line
    # move, the planned edge does not; vision keeps seeing the edge on target
    h = nav.run.heading_rad
    nav._move_frame(0.0, (nav.pose.x_m, nav.pose.y_m), (-0.12 * math.sin(h), 0.12 * math.cos(h)))
    n0 = len(nav._loc_lat)
    for _ in range(160):
        b.step()  # 8 s: distrust_s, settle_m, then the run's middle
    xb = nav.vehicle.cutter_forward_m
    (ym, am), (yp, ap) = (line_in_vehicle(ln, nav.pose) for ln in (nav.edge.line, nav.planned_edge()))
    gap = ym + xb * math.tan(am) - yp - xb * math.tan(ap)  # held edge vs planned edge at the bar
    if on:
        assert len(nav._loc_lat) - n0 >= 50
        assert abs(gap) < nav.config.localise.lateral_deadband_m + 0.01  # the frame is back
    else:
        assert len(nav._loc_lat) == n0 and nav.edge._tracked_m == -math.inf
        assert abs(gap) == pytest.approx(0.12, abs=0.01)  # still off


def test_parallel_first_line_locks_at_once_a_slanted_one_waits():
    """`first_lock_parallel_deg`: with probation on, a first line within that of the planned
    edge's direction locks on its first frame; the patch's +7.7 deg border still waits (and a
    line met while a probation runs waits too)."""
    plan = EdgeLine(0.0, EDGE_Y, 0.0)
    f = follower(first_lock_travel_m=1.0, first_lock_parallel_deg=3.0)
    assert f.measure(Pose2D(), EDGE_Y, 1.0, 0.0, plan=plan)
    g = follower(first_lock_travel_m=1.0, first_lock_parallel_deg=3.0)
    assert not g.measure(Pose2D(), EDGE_Y, 7.7, 0.0, plan=plan)
    assert not g.measure(Pose2D(0.12, 0.0, 0.0), EDGE_Y, 1.0, 0.2, plan=plan)  # probation runs
    # the border as first seen at +7.7 deg (seed 33's west runs: +7..+12): never locked on the bend
    seen_from_start = lambda xc: patch_border(xc - 0.5)  # noqa: E731
    res = drive(follower(first_lock_travel_m=1.0, first_lock_parallel_deg=3.0), seen_from_start, 40)
    assert not any(used for x, used, _, _ in res if x < 1.5)
    # the limit of the shortcut: a first frame that meets the bending border where it runs parallel
    # (here 1.3 deg at the camera's first view) locks at once, and the bend is followed
    res = drive(follower(first_lock_travel_m=1.0, first_lock_parallel_deg=3.0), patch_border, 40)
    assert res[0][1]
    h = follower(first_lock_travel_m=1.0, first_lock_parallel_deg=0.0)
    assert not h.measure(Pose2D(), EDGE_Y, 1.0, 0.0, plan=plan)  # 0: every first line waits
