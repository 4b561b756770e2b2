"""The run's first edge, locked where the turn put the bar, keeps the odometry frame on the field
however far off the plan lies (`localise.on_target_offset_m`, session 9)."""

from __future__ import annotations

import math

import pytest
from navhelpers import Bench, default_follower

from wheatnav.camera.model import Pose2D
from wheatnav.nav.config import load_nav_config
from wheatnav.nav.control import EdgeFollower, EdgeLine, line_in_vehicle
from wheatnav.sim.vehicle import VehicleParams


def _plan_gap_m(nav) -> float:
    """The held edge minus the planned edge at the bar, vehicle frame, metres (+ = held left)."""
    xb = nav.vehicle.cutter_forward_m
    (y1, a1), (y2, a2) = (line_in_vehicle(ln, nav.pose) for ln in (nav.edge.line, nav.planned_edge()))
    return (y1 + xb * math.tan(a1)) - (y2 + xb * math.tan(a2))


def _frame_off(nav, left_m: float) -> None:
    """Move the odometry frame ``left_m`` to the left of the run (the pose and everything held in
    it; the plan stays on the field): what the along error of the last run's end leaves sideways
    after a turn under wheel slip."""
    h = nav.run.heading_rad
    nav._move_frame(0.0, (0.0, 0.0), (-left_m * math.sin(h), left_m * math.cos(h)))


@pytest.mark.parametrize("key_m", [1.5, 0.0])
def test_first_lock_on_target_moves_a_frame_far_off_the_plan_back_onto_the_edge(key_m):
    # The vehicle sits on its line (vision sees the edge on target every frame) but the frame is
    # 0.8 m off: beyond max_offset_m, so with the key off lateral localisation never corrects it
    # (the planned edge, the restarts' gate and the fallback stay 0.8 m beside the real edge); on,
    # the run's first line -- locked on target and held since -- moves the frame back.
    b = Bench(12.0, 8.0, **{"localise.on_target_offset_m": key_m}).to_follow()
    nav = b.nav
    lc = nav.config.localise
    assert lc.max_offset_m < 0.8 < lc.persistent_offset_m
    b.step()
    assert nav.edge.line is not None and nav.edge.on_target and not nav.edge.off_plan
    _frame_off(nav, 0.8)
    assert _plan_gap_m(nav) == pytest.approx(0.8, abs=0.02)
    for _ in range(120):  # 6 s at the run's speed: past settle_m, short of the end margin
        b.step()
    assert nav.edge.on_target
    assert nav.travelled_m < nav.expected_run_m() - lc.end_margin_m
    if key_m > 0:
        # 20 % a frame of the part beyond the 2 cm dead band: back to the dead band
        assert abs(_plan_gap_m(nav)) == pytest.approx(lc.lateral_deadband_m, abs=0.01)
    else:
        assert _plan_gap_m(nav) == pytest.approx(0.8, abs=0.02)


def test_the_on_target_limit_does_not_reach_a_frame_farther_off_nor_a_relocked_line():
    b = Bench(12.0, 8.0, **{"localise.on_target_offset_m": 1.5}).to_follow()
    nav = b.nav
    b.step()
    _frame_off(nav, -1.7)  # beyond the key (into the field): a wrong line rather than the frame
    for _ in range(60):
        b.step()
    assert _plan_gap_m(nav) == pytest.approx(-1.7, abs=0.02)
    # a line that was re-locked is no longer the run's first lock: only max_offset_m
    b2 = Bench(12.0, 8.0, **{"localise.on_target_offset_m": 1.5}).to_follow()
    b2.step()
    b2.nav.edge.on_target = False
    _frame_off(b2.nav, 0.8)
    for _ in range(60):
        b2.step()
    assert _plan_gap_m(b2.nav) == pytest.approx(0.8, abs=0.02)


@pytest.mark.parametrize("key_m", [1.5, 0.0])
def test_an_on_target_first_edge_is_not_judged_outside_the_field_by_a_frame_that_is_off(key_m):
    # Lap 1's south run follows the field's border. The frame is 1.1 m off to the outside (the
    # last run's along error, sideways after the turn): the border edge, seen where the turn put
    # the bar, lies "1.1 m outside the field" in it -- beyond field_margin_m, so with the key off
    # it is ignored (no line all along; the follower drives the planned edge 1.1 m beside it);
    # on, it is the run's first line, and the frame follows it back.
    b = Bench(12.0, 8.0, **{"localise.on_target_offset_m": key_m}).to_follow()
    nav = b.nav
    assert nav.run.side == "south" and nav.config.localise.field_margin_m < 1.1
    nav.edge.reset()  # as at a run's start: nothing held yet
    _frame_off(nav, 1.1)
    assert not nav._edge_in_field(nav.pose, 0.0, 0.0)
    for _ in range(10):  # 0.5 s (the synthetic edge stays on target wherever the vehicle steers)
        b.step()
    if key_m > 0:
        assert nav.edge.line is not None and nav.edge.on_target
        for _ in range(110):
            b.step()
        assert abs(_plan_gap_m(nav)) < 0.05
    else:
        assert nav.edge.line is None


def test_on_target_marks_only_a_first_lock_near_the_target_held_since():
    f = default_follower()
    pose = Pose2D(0.0, 0.0, 0.0)
    plan = EdgeLine(0.0, f.target_offset_m, 0.0)
    assert f.measure(pose, f.target_offset_m - 0.2, 0.0, 0.0, plan=plan)  # within max_initial_offset_m
    assert f.on_target
    # fused updates keep it
    assert f.measure(pose, f.target_offset_m - 0.19, 0.0, 0.1, plan=plan)
    assert f.on_target
    # outliers that agree re-lock on another line: no longer the first lock
    got = [f.measure(pose, f.target_offset_m + 0.3, 0.0, 0.2 + 0.1 * k, plan=plan)
           for k in range(f.c.relock_frames)]
    assert got[-1] and not f.on_target
    # a new run; a first lock far from the target (taken after hold_s as a persistent line) is not
    f.reset()
    assert not f.on_target
    n = 2 * f.c.relock_frames
    got = [f.measure(pose, f.target_offset_m + 0.9, 0.0, 10.0 + 0.3 * k, plan=plan) for k in range(n + 6)]
    assert any(got) and not f.on_target and f.off_plan
    # a restart after the held line went stale is not either
    f.reset()
    assert f.measure(pose, f.target_offset_m, 0.0, 20.0, plan=plan) and f.on_target
    assert f.measure(pose, f.target_offset_m + 0.05, 0.0, 20.0 + 2.0 * f.c.hold_s, plan=plan)
    assert not f.on_target
    # nor a distrusted one
    f.reset()
    assert f.measure(pose, f.target_offset_m, 0.0, 30.0, plan=plan) and f.on_target
    f.distrust(plan, 30.1)
    assert not f.on_target


@pytest.mark.parametrize("on", [True, False])
def test_the_maps_gate_passes_frames_fused_into_the_on_target_first_line(on):
    # A trusted map drawn in a frame that is 0.5 m off: its edge lies 0.5 m beside the one seen
    # where the turn put the bar. The first frame (no map edge yet at a run's start) locks the
    # line on target; with the key the map's gate passes the frames that would be fused into it
    # (the line stays fresh: the map is overruled for the run); without, it refuses them and the
    # line goes stale. A frame far from the held line is still refused by the map.
    import dataclasses

    cfg = load_nav_config()
    f = EdgeFollower(VehicleParams(), dataclasses.replace(cfg.edge, on_target_over_prior=on),
                     cfg.drive.overlap_m, 0.5)
    pose = Pose2D(0.0, 0.0, 0.0)
    t = f.target_offset_m
    prior = EdgeLine(0.0, t + 0.5, 0.0)
    assert f.measure(pose, t + 0.05, 0.0, 0.0)  # the run's first frame, no map edge yet
    assert f.on_target
    got = [f.measure(pose, t + 0.05 + 0.01 * k, 0.0, 0.2 * (k + 1), prior=prior) for k in range(8)]
    assert got == [on] * 8
    assert f.prior_off is on
    if on:
        assert f.prior_overrides == 1
        # a line far from the held one is no fused frame: the follower's own outlier gate refuses it
        assert not f.measure(pose, t + 0.45, 0.0, 2.0, prior=prior)
    else:
        # without the key the map refuses every one of them
        assert f.prior_rejected == 8 and f.prior_overrides == 0


def test_the_on_target_limit_is_on_in_the_packaged_config():
    cfg = load_nav_config()
    lc = cfg.localise
    assert lc.on_target_offset_m == pytest.approx(1.5)
    assert lc.on_target_offset_m > max(lc.max_offset_m, lc.persistent_offset_m)
    assert cfg.edge.on_target_over_prior
