"""Steering controllers with numbers: pure pursuit values, convergence, slip bias, outliers."""

import math

import numpy as np
import pytest

from wheatnav.camera.model import Pose2D
from wheatnav.interfaces import DriveCommand
from wheatnav.nav.config import CentroidConfig, EdgeConfig
from wheatnav.nav.control import (
    CentroidController,
    EdgeFollower,
    EdgeLine,
    edge_to_odom,
    line_in_vehicle,
)
from wheatnav.sim.vehicle import Vehicle, VehicleParams, world_to_local

VP = VehicleParams(cutter_left_m=0.0)  # bar centred: the edge target is +0.5 m


def follower(**kw):
    return EdgeFollower(VP, EdgeConfig(**kw), overlap_m=0.10, camera_forward_m=0.5)


def test_line_round_trip_through_the_odometry_frame():
    pose = Pose2D(4.0, -1.0, 2.0)
    line = edge_to_odom(pose, 0.42, 3.0, camera_forward_m=0.5)
    y0, rel = line_in_vehicle(line, pose)
    assert math.degrees(rel) == pytest.approx(3.0)
    # Offset at the rear axle = offset at the camera foot minus 0.5 m * tan(angle).
    assert y0 == pytest.approx(0.42 - 0.5 * math.tan(math.radians(3.0)))


def test_offset_camera_mount_is_accounted_for():
    f = EdgeFollower(VehicleParams(cutter_left_m=-0.5), EdgeConfig(), 0.10, camera_forward_m=0.5,
                     camera_left_m=0.0)
    assert f.target_offset_m == pytest.approx(0.0)  # bar's left end - overlap = under the camera
    f.measure(Pose2D(), 0.0, 0.0, 0.0)
    assert f.steer(Pose2D(), 0.0, 0.0) == pytest.approx(0.0, abs=1e-9)
    g = EdgeFollower(VP, EdgeConfig(), 0.10, camera_forward_m=0.5, camera_left_m=0.3)
    g.measure(Pose2D(), 0.2, 0.0, 0.0)  # 0.2 m left of a camera mounted 0.3 m left: on target
    assert g.lateral_error_m(Pose2D()) == pytest.approx(0.0)


def test_on_target_gives_zero_steering():
    f = follower()
    pose = Pose2D()
    f.measure(pose, 0.5, 0.0, 0.0)  # edge exactly at bar left end - overlap
    assert f.target_offset_m == pytest.approx(0.5)
    assert f.lateral_error_m(pose) == pytest.approx(0.0)
    assert f.steer(pose, 0.0, 0.0) == pytest.approx(0.0, abs=1e-9)


def test_pure_pursuit_value_for_a_10cm_offset():
    f = follower(lookahead_m=1.6)
    pose = Pose2D()
    f.measure(pose, 0.6, 0.0, 0.0)  # vehicle 10 cm too far right
    curv = 2 * 0.1 / (1.6**2 + 0.1**2)
    expect = math.degrees(math.atan(VP.wheelbase_m * curv))
    assert f.steer(pose, 0.0, 0.0) == pytest.approx(expect, abs=1e-6)  # about +4.0 deg (left)
    assert expect == pytest.approx(4.0, abs=0.05)


def test_edge_is_held_then_the_fallback_takes_over():
    f = follower(hold_s=1.0)
    assert f.steer(Pose2D(), 0.05, 0.0) is None  # never seen, no fallback
    f.measure(Pose2D(), 0.6, 0.0, 0.0)
    assert f.steer(Pose2D(), 0.05, 0.9) > 3.0  # held: 10 cm off, steer left
    assert f.steer(Pose2D(), 0.05, 1.1) is None  # stale and no fallback
    assert f.steer(Pose2D(), 0.05, 1.1, fallback=EdgeLine(0.0, 0.5, 0.0)) == pytest.approx(0.0, abs=1e-9)


def test_planned_fallback_without_any_edge():
    f = follower()
    planned = EdgeLine(0.0, 0.6, 0.0)  # edge 10 cm further left than the target (+0.5)
    d = f.steer(Pose2D(), 0.05, 0.0, fallback=planned)
    assert d == pytest.approx(math.degrees(math.atan(VP.wheelbase_m * 2 * 0.1 / (1.6**2 + 0.01))))


def test_outliers_are_rejected():
    f = follower(max_jump_m=0.35, max_angle_change_deg=8.0)
    pose = Pose2D()
    assert f.measure(pose, 0.5, 0.0, 0.0)
    assert not f.measure(pose, 1.0, 0.0, 0.1)  # 50 cm jump
    assert not f.measure(pose, 0.5, 12.0, 0.2)  # 12 deg turn of the edge
    assert not f.measure(pose, 0.5, 40.0, 0.3)  # beyond max_angle_deg
    assert f.rejected == 3
    assert f.lateral_error_m(pose) == pytest.approx(0.0)


def _closed_loop(slip, start_offset_m, seed=1, distance_m=20.0, noise_m=0.0):
    """Follow a straight edge along +x at y = 0 with the vehicle model; returns bar errors (m)."""
    vp = VehicleParams(slip=slip, cutter_left_m=0.0)
    v = Vehicle(vp, Pose2D(0.0, -0.5 - start_offset_m, 0.0), seed=seed)
    f = EdgeFollower(vp, EdgeConfig(), 0.10, camera_forward_m=0.5)
    rng = np.random.default_rng(seed)
    t, dt = 0.0, 0.05
    errs, xs = [], []
    odo_pose = v.pose  # the follower may use the true pose as odometry here
    k = 0
    while v.pose.x_m < distance_m:
        if k % 4 == 0:  # 5 frames/s
            # Edge y = 0 seen from the camera: offset at the camera foot, angle vs heading.
            cam_x = v.pose.x_m + math.cos(v.pose.heading_rad) * 0.5
            cam_y = v.pose.y_m + math.sin(v.pose.heading_rad) * 0.5
            _, lat = world_to_local(Pose2D(cam_x, cam_y, v.pose.heading_rad), cam_x, 0.0)
            ang = -math.degrees(v.pose.heading_rad)
            # Offset measured perpendicular-ish at the camera foot (small angles).
            off = float(lat) / math.cos(v.pose.heading_rad) + rng.normal(0, noise_m)
            f.measure(odo_pose, off, ang, t)
        d = f.steer(v.pose, dt, t) or 0.0
        v.command(DriveCommand(max(-40, min(40, d)), 0.6))
        v.step(dt)
        odo_pose = v.pose
        t += dt
        k += 1
        bar_left_y = v.pose.y_m + math.sin(v.pose.heading_rad) * vp.cutter_forward_m + 0.6 * math.cos(
            v.pose.heading_rad)
        errs.append(0.0 - (bar_left_y - 0.10))  # edge position minus target (bar end - overlap)
        xs.append(v.pose.x_m)
    return np.array(xs), np.array(errs)


def test_edge_following_converges_from_10cm():
    xs, e = _closed_loop(0.0, 0.10)
    assert abs(e[0]) == pytest.approx(0.10, abs=0.01)
    settled = e[xs > 5.0]
    assert np.sqrt(np.mean(settled**2)) < 0.01
    assert np.abs(settled).max() < 0.02


def test_edge_following_removes_side_slip_bias():
    xs, e = _closed_loop(0.10, 0.0, seed=4, distance_m=30.0, noise_m=0.01)
    settled = e[xs > 5.0]
    assert np.sqrt(np.mean(settled**2)) < 0.03
    assert abs(settled.mean()) < 0.015


def test_centroid_controller_is_proportional():
    c = CentroidController(CentroidConfig(k_deg=25.0, setpoint=0.0, filter_alpha=1.0))
    assert c.steer() is None
    c.measure(0.5, True)
    assert c.steer() == pytest.approx(-12.5)  # crop right of centre: steer right
    c.measure(None, False)  # no crop: keep the last value
    assert c.steer() == pytest.approx(-12.5)
    c2 = CentroidController(CentroidConfig(k_deg=20.0, filter_alpha=0.5))
    c2.measure(0.4, True)
    c2.measure(0.0, True)
    assert c2.steer() == pytest.approx(-4.0)


def test_edgeline_is_frozen():
    with pytest.raises(AttributeError):
        EdgeLine(0, 0, 0).x_m = 1.0


def test_consistent_outliers_relock_the_edge():
    f = follower(max_jump_m=0.2, relock_frames=5, relock_spread_m=0.1)
    pose = Pose2D()
    f.measure(pose, 0.5, 0.0, 0.0)
    results = [f.measure(pose, 0.8 + 0.01 * (k % 2), 0.0, 0.2 * (k + 1)) for k in range(5)]
    assert results == [False, False, False, False, True]
    assert f.relocks == 1
    assert f.lateral_error_m(pose) == pytest.approx(0.3, abs=0.02)
    # Scattered outliers never re-lock.
    g = follower(max_jump_m=0.2, relock_frames=5, relock_spread_m=0.1)
    g.measure(pose, 0.5, 0.0, 0.0)
    for k in range(8):
        assert not g.measure(pose, 0.8 if k % 2 else 0.1, 0.0, 0.1 * (k + 1))


def test_first_edge_far_from_target_waits_for_patience():
    f = follower(max_initial_offset_m=0.4, hold_s=1.5)
    pose = Pose2D()
    assert not f.measure(pose, 1.2, 0.0, 0.0)  # 0.7 m from the target: not at once
    assert not f.measure(pose, 1.2, 0.0, 1.0)
    assert f.measure(pose, 1.2, 0.0, 1.6)  # nothing better came: the turn was off
    assert follower().measure(pose, 0.7, 0.0, 0.0)  # near the target: at once


def test_distrust_replaces_the_edge_and_blocks_relocking():
    f = follower(max_jump_m=0.2, relock_frames=3, relock_spread_m=0.1, distrust_s=3.0)
    pose = Pose2D()
    f.measure(pose, 1.0, 0.0, 0.0)  # a wrong edge was being followed
    f.distrust(EdgeLine(0.0, 0.5, 0.0), 1.0)  # the planned one
    assert f.lateral_error_m(pose) == pytest.approx(0.0)
    for k in range(6):  # the wrong edge keeps coming: no re-lock while distrusted
        assert not f.measure(pose, 1.0, 0.0, 1.2 + 0.2 * k)
    assert f.lateral_error_m(pose) == pytest.approx(0.0)
    assert [f.measure(pose, 1.0, 0.0, 4.5 + 0.2 * k) for k in range(3)][-1]  # later it may


def _dead_reckoned_loop(slip, seed, distance_m=30.0, **cfg):
    """Follow a straight edge (y = 0, along +x) with the follower on wheel odometry only (the
    pose the wheels and the steering report, without the drift the slip adds), like the
    navigator; returns (follower, x positions, bar errors in m, true lateral slip ratios)."""
    from wheatnav.sim.vehicle import arc_step

    vp = VehicleParams(slip=slip, cutter_left_m=0.0)
    v = Vehicle(vp, Pose2D(0.0, -0.5, 0.0), seed=seed)
    f = EdgeFollower(vp, EdgeConfig(**cfg), 0.10, camera_forward_m=0.5)
    odo = v.pose
    t, dt, k = 0.0, 0.05, 0
    xs, errs, lat = [], [], []
    while v.pose.x_m < distance_m:
        if k % 4 == 0:
            cam_x = v.pose.x_m + math.cos(v.pose.heading_rad) * 0.5
            cam_y = v.pose.y_m + math.sin(v.pose.heading_rad) * 0.5
            _, off = world_to_local(Pose2D(cam_x, cam_y, v.pose.heading_rad), cam_x, 0.0)
            f.measure(odo, float(off) / math.cos(v.pose.heading_rad), -math.degrees(v.pose.heading_rad), t)
        d = f.steer(odo, dt, t) or 0.0
        v.command(DriveCommand(max(-40, min(40, d)), 0.6))
        before = v.state
        v.step(dt)
        ds = 0.5 * (before.speed_mps + v.state.speed_mps) * dt
        steer = 0.5 * (before.steer_deg + v.state.steer_deg)
        odo = arc_step(odo, ds, math.tan(math.radians(steer)) / vp.wheelbase_m)
        if f.crab_rad:  # what the navigator's dead reckoning does with the learnt crab angle
            lat_m = math.tan(f.crab_rad) * abs(ds)
            odo = Pose2D(odo.x_m - math.sin(odo.heading_rad) * lat_m, odo.y_m + math.cos(odo.heading_rad) * lat_m,
                         odo.heading_rad)
        t += dt
        k += 1
        bar_left_y = v.pose.y_m + math.sin(v.pose.heading_rad) * vp.cutter_forward_m + 0.6 * math.cos(
            v.pose.heading_rad)
        errs.append(0.0 - (bar_left_y - 0.10))
        xs.append(v.pose.x_m)
        lat.append(v.last_slip[1])
    return f, np.array(xs), np.array(errs), np.array(lat)


def test_crab_angle_is_learnt_from_the_edge_creep_under_side_slip():
    # 10 % slip, seed 3: the vehicle drifts sideways ~4 deg; the follower works on wheel
    # odometry (no drift in it), so the edge creeps across the odometry frame. The learnt
    # crab angle matches the true drift angle of the last 10 m within 1 deg, and the bar
    # holds its line within 2 cm RMS.
    f, xs, e, lat = _dead_reckoned_loop(0.10, seed=3, crab_gain=0.05)
    true_deg = math.degrees(math.atan(float(np.mean(lat[xs > xs[-1] - 10.0]))))
    assert abs(true_deg) > 3.0
    assert math.degrees(f.crab_rad) == pytest.approx(true_deg, abs=1.0)
    settled = e[xs > 8.0]
    assert np.sqrt(np.mean(settled**2)) < 0.02
    # Learning off: nothing learnt; no slip: nothing (noise) learnt either.
    g, _, _, _ = _dead_reckoned_loop(0.10, seed=3, crab_gain=0.0)
    assert g.crab_rad == 0.0
    h, _, _, _ = _dead_reckoned_loop(0.0, seed=3, crab_gain=0.05)
    assert abs(math.degrees(h.crab_rad)) < 0.3


def test_stale_line_far_from_the_plan_relocks_on_a_steady_line_only():
    # The held line went stale (no fused edge for hold_s); the frame is 0.7 m off after a turn,
    # so the real edge lies 0.7 m from the planned one (beyond plan_gate_m): a line seen
    # steadily on 2 * relock_frames frames is taken, a jumping one never.
    pose = Pose2D()
    plan = EdgeLine(0.0, 0.5, 0.0)  # the planned edge, on the target
    f = follower(hold_s=1.5, relock_frames=5, relock_spread_m=0.1)
    assert f.measure(pose, 0.5, 0.0, 0.0, plan=plan)
    got = [f.measure(pose, 1.2 + 0.01 * (k % 2), 0.0, 2.0 + 0.2 * k, plan=plan) for k in range(10)]
    assert got == [False] * 9 + [True]
    assert f.lateral_error_m(pose) == pytest.approx(0.7, abs=0.02)
    g = follower(hold_s=1.5, relock_frames=5, relock_spread_m=0.1)
    assert g.measure(pose, 0.5, 0.0, 0.0, plan=plan)
    assert not any(g.measure(pose, 1.2 + (0.4 if k % 2 else 0.0), 0.0, 2.0 + 0.2 * k, plan=plan)
                   for k in range(20))
    assert g.lateral_error_m(pose) == pytest.approx(0.0, abs=1e-9)


def test_pursuit_approaches_a_far_line_at_a_limited_angle():
    # 0.7 m off: the offset part is capped at lookahead * tan(max_approach_deg), so the steering
    # is the one for that offset; small offsets are unchanged (the 10 cm value above).
    f = follower(lookahead_m=1.6, max_approach_deg=12.0)
    f.line = EdgeLine(0.0, 1.2, 0.0)  # the edge 0.7 m left of its target (+0.5)
    cap = 1.6 * math.tan(math.radians(12.0))
    curv = 2 * cap / (1.6**2 + cap**2)
    assert f.steer(Pose2D(), 0.0, 0.0) == pytest.approx(math.degrees(math.atan(VP.wheelbase_m * curv)), abs=1e-6)
    off = follower(lookahead_m=1.6, max_approach_deg=0.0)
    off.line = EdgeLine(0.0, 1.2, 0.0)
    assert off.steer(Pose2D(), 0.0, 0.0) > f.steer(Pose2D(), 0.0, 0.0) + 8.0
    # closed loop from 0.7 m: the heading never turns more than ~the limit onto the line
    # (uncapped: 17 deg here, 25-30 deg after a turn in the loop), and the bar still converges
    for cfg, lo, hi in ((EdgeConfig(max_approach_deg=12.0), 10.0, 14.0), (EdgeConfig(max_approach_deg=0.0), 15.0, 90.0)):
        v = Vehicle(VP, Pose2D(0.0, -1.2, 0.0))
        g = EdgeFollower(VP, cfg, 0.10, camera_forward_m=0.5)
        g.line = EdgeLine(0.0, 0.0, 0.0)  # the edge y = 0, known exactly (bar 0.7 m right of it)
        head = []
        for _ in range(400):
            v.command(DriveCommand(max(-40, min(40, g.steer(v.pose, 0.05, 0.0))), 0.6))
            v.step(0.05)
            head.append(math.degrees(v.pose.heading_rad))
        assert lo <= max(head) <= hi
        bar_y = v.pose.y_m + 0.6 * math.cos(v.pose.heading_rad) + VP.cutter_forward_m * math.sin(v.pose.heading_rad)
        assert bar_y - 0.10 == pytest.approx(0.0, abs=0.01)


def test_steady_line_overrules_a_wrong_map_prior_jumping_one_never():
    # After a turn under slip the odometry frame -- and the cut map drawn in it -- is 0.5 m off
    # sideways: the map's prior puts the edge on the target (+0.5), vision sees it steadily at
    # +1.0 (no edge held). With relock_over_prior the line is taken after 2 * relock_frames agreeing frames, and
    # the map gates nothing more this run; without it (before) it was refused for the whole run.
    # A line that jumps about (straw) is never taken.
    pose = Pose2D()
    prior = EdgeLine(0.0, 0.5, 0.0)

    def feed(f, offsets):
        return [f.measure(pose, o, 0.0, 0.1 * k, prior=prior, prior_gate_m=0.25, plan=prior)
                for k, o in enumerate(offsets)]

    f = follower(relock_frames=5, relock_spread_m=0.1, relock_over_prior=True)
    got = feed(f, [1.0 + 0.01 * (k % 2) for k in range(12)])
    assert got == [False] * 9 + [True] * 3
    assert f.prior_off and f.prior_overrides == 1
    assert f.lateral_error_m(pose) == pytest.approx(0.5, abs=0.02)
    off = follower(relock_frames=5, relock_spread_m=0.1, relock_over_prior=False)
    assert not any(feed(off, [1.0 + 0.01 * (k % 2) for k in range(30)]))
    assert off.line is None and off.prior_rejected == 30
    jumpy = follower(relock_frames=5, relock_spread_m=0.1, relock_over_prior=True)
    assert not any(feed(jumpy, [1.0 if k % 2 else 1.3 for k in range(30)]))
    assert not jumpy.prior_off
    # next to a held (fresh) edge the map agrees with, the same steady line is straw: refused
    held = follower(relock_frames=5, relock_spread_m=0.1, relock_over_prior=True)
    assert held.measure(pose, 0.5, 0.0, 0.0, prior=prior, prior_gate_m=0.25)
    got = [held.measure(pose, 1.0 + 0.01 * (k % 2) if k % 3 else 0.5, 0.0, 0.1 * (k + 1), prior=prior,
                        prior_gate_m=0.25) for k in range(30)]
    assert not held.prior_off and held.lateral_error_m(pose) == pytest.approx(0.0, abs=0.01)
    assert got == [k % 3 == 0 for k in range(30)]
    # a line the map agrees with is fused at once, as before
    assert follower().measure(pose, 0.55, 0.0, 0.0, prior=prior, prior_gate_m=0.25)


def test_first_edge_on_target_overrules_a_wrong_map_prior():
    # The turn meant to put the bar on its target, and vision sees the edge there (+0.55, target
    # +0.5); the map -- in an odometry frame the turn moved off under slip -- puts it 0.45 m right.
    # With first_lock_over_prior (opt-in) the first edge is taken when relock_frames such frames agree, and the map gates nothing
    # more this run (before: refused, and the vehicle steered onto the map's wrong edge). Frames
    # that scatter (the corner seen after the turn), or an edge not near the target: gated as before.
    pose = Pose2D()
    prior = EdgeLine(0.0, 0.05, 0.0)

    def feed(f, offsets, angle=0.0):
        return [f.measure(pose, o, angle, 0.1 * k, prior=prior, prior_gate_m=0.25) for k, o in enumerate(offsets)]

    f = follower(relock_frames=5, relock_spread_m=0.1, first_lock_over_prior=True)
    assert feed(f, [0.55 + 0.01 * (k % 2) for k in range(7)]) == [False] * 4 + [True] * 3
    assert f.prior_off and f.prior_overrides == 1
    assert f.lateral_error_m(pose) == pytest.approx(0.055, abs=0.01)
    off = follower(relock_frames=5, first_lock_over_prior=False, relock_over_prior=False)
    assert not any(feed(off, [0.55] * 20))
    assert off.line is None
    scatter = follower(relock_frames=5, relock_spread_m=0.1, relock_over_prior=False, first_lock_over_prior=True)
    assert not any(feed(scatter, [0.55 if k % 2 else 0.75 for k in range(20)]))
    far = follower(relock_frames=5, relock_over_prior=False, first_lock_over_prior=True)  # 0.5 m from the target: not a first lock on target
    assert not any(feed(far, [1.0] * 20))
    steep = follower(relock_frames=5, relock_over_prior=False, first_lock_over_prior=True)  # at 15 deg to the heading
    assert not any(feed(steep, [0.55] * 20, angle=15.0))
    assert not (far.prior_off or steep.prior_off or scatter.prior_off)


def test_restart_after_a_stale_line_is_held_to_the_first_lock_angle():
    # The held line went stale (no fused edge for hold_s); the next single frame restarts the
    # line -- but only near parallel to the heading, as a first lock: a line at 14 deg (the corner's
    # bend, straw, the vehicle's shadow) is refused, one at 3 deg taken. restart_max_angle_deg = 0:
    # any angle up to max_angle_deg restarts (before).
    pose = Pose2D()
    plan = EdgeLine(0.0, 0.5, 0.0)
    f = follower(hold_s=1.5, restart_max_angle_deg=10.0)
    assert f.measure(pose, 0.5, 0.0, 0.0, plan=plan)
    assert not f.measure(pose, 0.55, 14.0, 2.0, plan=plan)
    assert f.lateral_error_m(pose) == pytest.approx(0.0, abs=1e-9)  # still the held line
    assert f.measure(pose, 0.55, 3.0, 2.1, plan=plan)
    assert line_in_vehicle(f.line, pose)[1] == pytest.approx(math.radians(3.0), abs=1e-9)
    g = follower(hold_s=1.5, restart_max_angle_deg=0.0)
    assert g.measure(pose, 0.5, 0.0, 0.0, plan=plan)
    assert g.measure(pose, 0.55, 14.0, 2.0, plan=plan)
    # a fresh line's updates are not affected (the angle-change gate judges those)
    h = follower(hold_s=1.5, restart_max_angle_deg=10.0)
    assert h.measure(pose, 0.5, 6.0, 0.0, plan=plan)
    assert h.measure(pose, 0.5, 11.0, 0.1, plan=plan)
