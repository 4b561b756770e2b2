"""Navigator localisation: the odometry frame kept on the field by what vision sees ([localise])."""

from __future__ import annotations

import math

import pytest
from navhelpers import FIELD_END, Bench, default_follower

from wheatnav.camera.model import Pose2D
from wheatnav.interfaces import Odometry
from wheatnav.nav.control import EdgeLine, line_in_vehicle
from wheatnav.nav.navigator import NavState
from wheatnav.sim.vehicle import cutter_segment


def _bar_offset(nav, line):
    """Lateral position of ``line`` at the bar in the vehicle frame, metres."""
    y, a = line_in_vehicle(line, nav.pose)
    return y + nav.vehicle.cutter_forward_m * math.tan(a)


def _seed_line(nav, offset_m: float, angle_deg: float = 0.0) -> EdgeLine:
    """Put a tracked edge line ``offset_m`` left of the planned edge (at the bar), turned by
    ``angle_deg``, as if vision had followed it for 2 m."""
    p = nav.planned_edge()
    h = nav.run.heading_rad
    bar = cutter_segment(nav.vehicle, nav.pose).mean(axis=0)
    # the planned edge's point abreast of the bar, moved left by the offset
    t = (bar[0] - p.x_m) * math.cos(h) + (bar[1] - p.y_m) * math.sin(h)
    x0, y0 = p.x_m + t * math.cos(h), p.y_m + t * math.sin(h)
    line = EdgeLine(x0 - offset_m * math.sin(h), y0 + offset_m * math.cos(h), h + math.radians(angle_deg))
    nav.edge.line = line
    nav.edge._tracked_m = 2.0
    # a line put in place of the held one is no longer the run's first lock (the follower's
    # re-locks and restarts clear it too): localise.on_target_offset_m does not apply
    nav.edge.on_target = False
    return line


def test_tracked_edge_moves_the_frame_onto_the_planned_edge_and_steering_is_unchanged():
    b = Bench(12.0, 8.0).to_follow()
    nav = b.nav
    for _ in range(40):
        b.step()  # 2 s in: the run's middle
    _seed_line(nav, 0.30, angle_deg=3.0)
    rel_before = line_in_vehicle(nav.edge.line, nav.pose)
    n0 = len(nav._loc_lat)
    gap0 = _bar_offset(nav, nav.edge.line) - _bar_offset(nav, nav.planned_edge())
    assert gap0 == pytest.approx(0.30, abs=0.01)
    for _ in range(30):
        nav._localise_lateral()
    assert len(nav._loc_lat) == n0 + 30
    gap = _bar_offset(nav, nav.edge.line) - _bar_offset(nav, nav.planned_edge())
    # 30 fused frames at 20 % of the part beyond the 2 cm dead band: 0.28 * 0.8^30 of it is left
    lc = nav.config.localise
    assert gap == pytest.approx(lc.lateral_deadband_m, abs=0.003)
    # the held edge moved with the frame: relative to the vehicle it is where it was
    rel_after = line_in_vehicle(nav.edge.line, nav.pose)
    assert rel_after[0] == pytest.approx(rel_before[0], abs=1e-9)
    assert rel_after[1] == pytest.approx(rel_before[1], abs=1e-9)
    # and its direction came towards the run's (5 % a frame of the part beyond 1 deg:
    # 1 + 2 * 0.95^30 = 1.43 deg)
    da = math.degrees(nav.edge.line.angle_rad - nav.planned_edge().angle_rad)
    assert da == pytest.approx(1.0 + 2.0 * 0.95 ** 30, abs=0.1)
    # within the dead bands (vision's noise) nothing moves
    p0 = nav.pose
    _seed_line(nav, 0.015, angle_deg=0.5)
    nav._localise_lateral()
    assert nav.pose.x_m == pytest.approx(p0.x_m, abs=1e-9) and nav.pose.y_m == pytest.approx(p0.y_m, abs=1e-9)
    assert nav.pose.heading_rad == pytest.approx(p0.heading_rad, abs=1e-12)


def test_edge_far_from_the_plan_or_near_the_run_end_does_not_move_the_frame():
    b = Bench(12.0, 8.0).to_follow()
    nav = b.nav
    for _ in range(40):
        b.step()
    _seed_line(nav, 0.8)  # beyond max_offset_m: another line (straw, a far field), not the run's edge
    p0, n0 = nav.pose, len(nav._loc_lat)
    nav._localise_lateral()
    assert nav.pose == p0 and len(nav._loc_lat) == n0
    # near the expected end the edge bends into the corner: no correction either
    b.drive_to_end(extra_m=-1.0)
    _seed_line(nav, 0.2)
    p1 = nav.pose
    nav._localise_lateral()
    assert nav.pose == p1


def test_localisation_off_leaves_dead_reckoning_alone():
    b = Bench(12.0, 8.0, **{"localise.enabled": False}).to_follow()
    for _ in range(40):
        b.step()
    _seed_line(b.nav, 0.3)
    p0 = b.nav.pose
    b.nav._localise_lateral()
    assert b.nav.pose == p0


def test_cue_ended_run_moves_the_frame_along_by_the_part_beyond_the_cue_scatter():
    # The wheels read 0.8 m less than the ground covered (a cue 0.8 m "late" by odometry is the
    # same as odometry 0.8 m short): the frame moves along by along_gain * (0.8 - deadband).
    # (The cue's line is taken as measured: with eof.held_line_to_window, packaged, a cue held
    # from before the early window with no crop beyond confirming it moves nothing -- a patch
    # before the end, or the end, vision cannot tell: test_navigator_cue.py.)
    b = Bench(12.0, 8.0, **{"eof.held_line_to_window": False}).to_follow()
    nav = b.nav
    b.drive_to_end(extra_m=-0.8)  # the field ends (the cue begins) 0.8 m early by odometry
    h = nav.run.heading_rad
    before = nav.pose.x_m * math.cos(h) + nav.pose.y_m * math.sin(h)
    tr0 = nav.travelled_m
    assert b.until(NavState.END_OF_FIELD, FIELD_END, max_steps=40)
    after = nav.pose.x_m * math.cos(h) + nav.pose.y_m * math.sin(h)
    lc = nav.config.localise
    d = nav._loc_along[-1]
    # the end line the cue measured (eof.predict_line) is 0.8 m short of the planned one
    assert d == pytest.approx(-0.8, abs=0.05)
    assert nav.odo_scale == pytest.approx(1.0)
    moved = after - before - (nav.travelled_m - tr0)  # less what was driven meanwhile
    assert moved == pytest.approx(-lc.along_gain * (d + lc.along_deadband_m), abs=1e-6)
    assert moved > 0.25
    # a cue within the cue's own scatter moves nothing
    c = Bench(12.0, 8.0).to_follow()
    c.drive_to_end()
    assert c.until(NavState.END_OF_FIELD, FIELD_END, max_steps=40)
    assert abs(c.nav._loc_along[-1]) < c.nav.config.localise.along_deadband_m


def test_without_slip_a_measured_end_within_the_cue_scatter_moves_nothing():
    # a learnt scale of 1 (no slip): the odometry is the better of the two, as before
    b = Bench(12.0, 8.0, **{"localise.along_cue_sigma_m": 0.1}).to_follow()
    nav = b.nav
    assert nav.odo_scale == 1.0
    b.drive_to_end(extra_m=-0.2)
    p0 = nav.pose
    h = nav.run.heading_rad
    tr0 = nav.travelled_m
    assert b.until(NavState.END_OF_FIELD, FIELD_END, max_steps=40)
    moved = (nav.pose.x_m - p0.x_m) * math.cos(h) + (nav.pose.y_m - p0.y_m) * math.sin(h) - (nav.travelled_m - tr0)
    assert nav._loc_along[-1] == pytest.approx(-0.2, abs=0.06)
    assert abs(moved) < 1e-6


def test_pose_is_dead_reckoned_in_ground_metres_by_the_learnt_scale():
    b = Bench(12.0, 8.0).to_follow()
    nav = b.nav
    nav.odo_scale = 1.05
    p0 = nav.pose
    t = nav._t
    nav.step(t + 1.0, None, None, Odometry(t + 1.0, 0.6, 0.0))
    moved = math.hypot(nav.pose.x_m - p0.x_m, nav.pose.y_m - p0.y_m)
    # the learnt scale itself, well beyond the dead band (the cue's confirm frames read ~0.5 %
    # high without slip) ...
    db = nav.config.localise.scale_deadband
    assert moved == pytest.approx(0.6 / 1.05, abs=1e-4)
    # ... a ramp from 1 at the dead band to the scale at twice it
    nav.odo_scale = 1.0 + 1.5 * db
    assert nav._ground_scale() == pytest.approx(1.0 + db, abs=1e-12)
    nav.odo_scale = 1.007  # no slip: the pose is not shrunk
    p1, t1 = nav.pose, nav._t
    nav.step(t1 + 1.0, None, None, Odometry(t1 + 1.0, 0.6, 0.0))
    assert math.hypot(nav.pose.x_m - p1.x_m, nav.pose.y_m - p1.y_m) == pytest.approx(0.6, abs=1e-3)
    off = Bench(12.0, 8.0, **{"localise.enabled": False}).to_follow()
    off.nav.odo_scale = 1.05
    q0 = off.nav.pose
    off.nav.step(off.nav._t + 1.0, None, None, Odometry(off.nav._t + 1.0, 0.6, 0.0))
    assert math.hypot(off.nav.pose.x_m - q0.x_m, off.nav.pose.y_m - q0.y_m) == pytest.approx(0.6, abs=1e-3)


def test_relock_far_from_the_plan_needs_a_persistent_line():
    f = default_follower()
    pose = Pose2D(0.0, 0.0, 0.0)
    plan = EdgeLine(0.0, f.target_offset_m, 0.0)
    # locked on the planned edge (vision offset is from the camera foot, 0.5 m ahead)
    assert f.measure(pose, f.target_offset_m, 0.0, 0.0, plan=plan)
    # a line 1.5 m left that jumps about (straw, a far field's edge): never re-locked
    for i in range(20):
        f.measure(pose, f.target_offset_m + 1.5 + (0.3 if i % 2 else 0.0), 0.0, 0.1 * (i + 1), plan=plan)
    assert line_in_vehicle(f.line, pose)[0] == pytest.approx(f.target_offset_m, abs=0.01)
    # without the plan the same jumping line is re-locked on 5 agreeing frames in a row? no:
    # they do not agree either; a steady line 1.5 m off, seen on 10 frames, is re-locked (the
    # plan was off), but not on 5 (a plain re-lock must lie near the plan)
    g = default_follower()
    assert g.measure(pose, g.target_offset_m, 0.0, 0.0, plan=plan)
    for i in range(9):
        g.measure(pose, g.target_offset_m + 1.5, 0.0, 0.1 * (i + 1), plan=plan)
    assert line_in_vehicle(g.line, pose)[0] == pytest.approx(g.target_offset_m, abs=0.01)
    g.measure(pose, g.target_offset_m + 1.5, 0.0, 1.0, plan=plan)
    assert line_in_vehicle(g.line, pose)[0] == pytest.approx(g.target_offset_m + 1.5, abs=0.01)
    # a line 0.4 m off (within plan_gate_m) re-locks on relock_frames as before
    h = default_follower()
    assert h.measure(pose, h.target_offset_m, 0.0, 0.0, plan=plan)
    for i in range(5):
        h.measure(pose, h.target_offset_m + 0.4, 0.0, 0.1 * (i + 1), plan=plan)
    assert line_in_vehicle(h.line, pose)[0] == pytest.approx(h.target_offset_m + 0.4, abs=0.01)


def test_vision_edge_outside_the_field_is_ignored():
    # First run: west along the south border (y = 0), the edge on the bar's left is the border.
    # A vision edge 2 m further left lies in the gap (the neighbouring field's clean line):
    # ignored, so it is never re-locked on and followed out of the field; 0.3 m outside (the
    # frame's own error) is still judged by the follower.
    b = Bench(12.0, 8.0).to_follow()
    nav = b.nav
    on_target = nav.edge.target_offset_m - nav.camera.left_m
    assert nav._edge_in_field(nav.pose, on_target, 0.0)
    assert nav._edge_in_field(nav.pose, on_target + 0.3, 0.0)
    assert not nav._edge_in_field(nav.pose, on_target + 2.0, 0.0)
    assert nav._edge_in_field(nav.pose, None, None)  # nothing to judge
    off = Bench(12.0, 8.0, **{"localise.enabled": False}).to_follow()
    assert off.nav._edge_in_field(off.nav.pose, on_target + 2.0, 0.0)
    # in the loop: 10 steady frames of the gap's edge are not re-locked on (they would be, as a
    # persistent line, without the field check)
    for _ in range(30):
        b.step()
    y0 = _bar_offset(nav, nav.edge.line)
    from navhelpers import Obs
    for _ in range(20):
        b.step(Obs(edge_offset_m=on_target + 2.0))
    assert abs(_bar_offset(nav, nav.edge.line) - y0) < 0.1


def test_persistent_line_far_from_the_plan_moves_the_frame_by_as_much():
    # A line 0.8 m from the planned edge locked because it was seen steadily (edge.off_plan: the
    # frame is off after a turn under slip) corrects the frame, up to persistent_offset_m; the
    # same line locked as an ordinary one does not (max_offset_m), nor one beyond the limit.
    b = Bench(12.0, 8.0).to_follow()
    nav = b.nav
    for _ in range(40):
        b.step()
    lc = nav.config.localise
    assert lc.max_offset_m < 0.8 < lc.persistent_offset_m
    _seed_line(nav, 0.8)
    nav.edge.off_plan = True
    for _ in range(30):
        nav._localise_lateral()
    gap = _bar_offset(nav, nav.edge.line) - _bar_offset(nav, nav.planned_edge())
    assert gap == pytest.approx(lc.lateral_deadband_m, abs=0.003)
    _seed_line(nav, lc.persistent_offset_m + 0.1)
    p0 = nav.pose
    nav._localise_lateral()
    assert nav.pose == p0


def test_steady_line_after_the_held_one_went_stale_is_marked_off_plan():
    f = default_follower()
    pose = Pose2D(0.0, 0.0, 0.0)
    plan = EdgeLine(0.0, f.target_offset_m, 0.0)
    assert f.measure(pose, f.target_offset_m, 0.0, 0.0, plan=plan)
    assert not f.off_plan
    # nothing fused for longer than hold_s, then a steady line 0.9 m off the plan: re-locked
    # on 2 * relock_frames frames, as the frame's error
    n = 2 * f.c.relock_frames
    got = [f.measure(pose, f.target_offset_m + 0.9, 0.0, 3.0 + 0.1 * k, plan=plan) for k in range(n)]
    assert got == [False] * (n - 1) + [True]
    assert f.off_plan
    assert line_in_vehicle(f.line, pose)[0] == pytest.approx(f.target_offset_m + 0.9, abs=0.01)


def test_turn_stop_seeing_the_edge_on_target_snaps_a_frame_far_off_the_plan():
    # The turn is placed from the cue's end line, so at its stop vision sees the new run's edge
    # near the bar's target while the frame -- with an along-run error left from the run before --
    # puts the planned edge 1.2 m to the side (beyond max_offset_m, which lateral localisation never
    # corrects). The whole difference moves the frame; small ones (below turn_snap_min_m), an edge
    # not near the target, one beyond turn_snap_max_m, or the snap switched off: nothing moves.
    def bench(**kw):
        # the snap is off in the packaged config (session 5): switched on here at its tested range
        b = Bench(12.0, 8.0, **{"localise.turn_snap_max_m": 2.0, **kw}).to_follow()
        for _ in range(20):
            b.step()
        return b

    def offset_frame(nav, s):
        h = nav.run.heading_rad  # move the pose s to the right of the run: the plan lies s further left
        nav._move_frame(0.0, (0.0, 0.0), (s * math.sin(h), -s * math.cos(h)))

    b = bench()
    nav = b.nav
    tgt = nav.edge.target_offset_m
    assert _bar_offset(nav, nav.planned_edge()) == pytest.approx(tgt, abs=0.03)
    offset_frame(nav, 1.2)
    before = _bar_offset(nav, nav.planned_edge())
    assert before == pytest.approx(tgt + 1.2, abs=0.05)
    d = nav._snap_to_seen_edge((1.0, 0.04))
    assert d == pytest.approx(tgt + 0.04 - before, abs=1e-9)
    assert _bar_offset(nav, nav.planned_edge()) == pytest.approx(tgt + 0.04, abs=1e-6)
    for kw, shift, final in (({}, 0.6, (0.0, 0.0)),  # below turn_snap_min_m: lateral localisation's job
                             ({}, 1.2, (0.0, 0.35)),  # the bar not near its target at the stop
                             ({}, 2.5, (0.0, 0.0)),  # beyond turn_snap_max_m: not the run's edge
                             ({"localise.turn_snap_max_m": 0.0}, 1.2, (0.0, 0.0))):
        nb = bench(**kw)
        offset_frame(nb.nav, shift)
        p0 = nb.nav.pose
        assert nb.nav._snap_to_seen_edge(final) == 0.0
        assert nb.nav.pose == p0


def test_the_slip_weighted_along_move_is_off_in_the_packaged_config():
    # measured over the five slip rows it fixed the run it was made for and lost three others
    # (docs/navigation.md, session 8): kept as a switch, off
    from wheatnav.nav.config import load_nav_config

    assert load_nav_config(None).localise.along_cue_sigma_m == 0.0
