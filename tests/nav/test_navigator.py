"""Navigator state machine: one test per transition of `TRANSITIONS`, plus command checks."""

import math

import pytest
from navhelpers import FIELD_END, NO_CROP, Bench, Obs

from wheatnav.camera.model import Pose2D
from wheatnav.interfaces import ActuatorState
from wheatnav.nav.navigator import TRANSITIONS, Event, NavState
from wheatnav.sim.vehicle import arc_step

ON_TARGET = Obs()
TESTED: set[tuple[NavState, Event]] = set()


def mark_tested(state, event):
    TESTED.add((state, event))
    assert (state, event) in TRANSITIONS


# ---------------------------------------------------------------- START
def test_start_to_follow_when_ready_and_crop_seen():
    mark_tested(NavState.START, Event.READY)
    b = Bench()
    cmd = b.step(NO_CROP)
    assert b.nav.state is NavState.START and cmd.speed_mps == 0.0
    b.step(Obs())
    assert b.nav.state is NavState.FOLLOW
    cmd = b.step(Obs())
    assert cmd.speed_mps == pytest.approx(b.cfg.drive.speed_mps) and cmd.cutter_on


FAULT_INPUTS = {
    Event.ACTUATOR_FAULT: dict(actuator=ActuatorState.ESTOP),
    Event.GEOFENCE: dict(gps_xy=(100.0, 100.0)),
    Event.STOP_REQUEST: None,
    Event.NO_GPS: "no_gps",
    Event.CAMERA_FAULT: "camera_stall",  # no frame at all; the frozen camera: tests/nav/test_camera_health.py
}


def _apply_fault(b: Bench, event: Event, obs=ON_TARGET):
    spec = FAULT_INPUTS[event]
    if event is Event.STOP_REQUEST:
        b.nav.request_stop(b.t)
        return b.step(obs)
    if spec == "camera_stall":
        # Stale only while frames are wanted (a turn's open-loop segments need none).
        before = b.nav.state
        # At the start: still waiting for the motor controller (no frame makes it go).
        act = ActuatorState.NOT_CONNECTED if before is NavState.START else ActuatorState.READY
        for _ in range(2000):
            cmd = b.step(None, actuator=act)
            if b.nav.state is NavState.STOPPED:
                break
        last = b.nav.log.transitions[-1]
        assert (last["from"], last["event"], last["camera"]) == (before.value, "camera_fault", "stale")
        return cmd
    if spec == "no_gps":
        b.gps = None
        for _ in range(int(b.cfg.safety.gps_timeout_s / 0.05) + 5):
            cmd = b.step(obs)
            if b.nav.state is NavState.STOPPED:
                break
        return cmd
    if event is Event.GEOFENCE:
        # One wild fix is tolerated; geofence_fixes in a row are not.
        for _ in range(b.cfg.safety.geofence_fixes - 1):
            b.step(obs, **spec)
            assert b.nav.state is not NavState.STOPPED
    return b.step(obs, **spec)


def _bench_for(event):
    if event is Event.NO_GPS:
        b = Bench(**{"safety.require_gps": True})
        b.gps = (3.0, 1.0)  # a fix inside the field until the fault is applied
        return b
    if event is Event.CAMERA_FAULT:
        # A short timeout: END_OF_FIELD lasts under a second here.
        return Bench(**{"safety.camera_timeout_s": 0.25})
    return Bench()


@pytest.mark.parametrize("event", list(FAULT_INPUTS))
def test_start_faults_stop(event):
    mark_tested(NavState.START, event)
    b = _bench_for(event)
    cmd = _apply_fault(b, event, NO_CROP)
    assert b.nav.state is NavState.STOPPED and b.nav.stop_reason == event.value
    assert cmd.stop and not cmd.cutter_on


def test_start_not_connected_times_out_to_stopped():
    b = Bench()
    steps = int(b.cfg.safety.connect_timeout_s / 0.05)
    for _ in range(steps - 2):
        b.step(Obs(), actuator=ActuatorState.NOT_CONNECTED)
    assert b.nav.state is NavState.START
    for _ in range(4):
        b.step(Obs(), actuator=ActuatorState.NOT_CONNECTED)
    assert b.nav.state is NavState.STOPPED and b.nav.stop_reason == "actuator_fault"


# ---------------------------------------------------------------- FOLLOW
def test_follow_to_end_of_field_on_the_paper_cue():
    mark_tested(NavState.FOLLOW, Event.END_DETECTED)
    # (eof.far_from_distance off: with it this jump places the end line where the plan puts the
    # neighbour and ends the run on its first frame: tests/nav/test_navigator_distance_far.py)
    b = Bench(**{"eof.far_from_distance": False}).to_follow().drive_to_end()
    assert b.nav.state is NavState.FOLLOW
    expected = b.nav.expected_run_m()
    b.step(FIELD_END)
    assert b.nav.state is NavState.FOLLOW  # one frame is not enough (confirm_frames = 2)
    assert b.until(NavState.END_OF_FIELD, FIELD_END, max_steps=10)
    ev = b.nav.log.eof_events[-1]
    assert ev["source"] == "vision" and ev["reason"] == "distance_jump"
    assert ev["travelled_m"] == pytest.approx(expected, abs=0.15)


def test_follow_cue_far_before_the_planned_end_is_rejected():
    b = Bench(12.0, 8.0).to_follow()
    while b.nav.travelled_m < 4.0:
        b.step(Obs())
    for _ in range(40):
        b.step(FIELD_END)
    assert b.nav.state is NavState.FOLLOW
    assert len(b.nav.log.rejected_eof) >= 1


def test_follow_fires_from_odometry_when_the_cue_never_comes():
    b = Bench().to_follow()
    assert b.until(NavState.END_OF_FIELD, Obs(), max_steps=2000)
    ev = b.nav.log.eof_events[-1]
    assert ev["source"] == "odometry"
    exp = b.nav.expected_run_m()
    # the plan's 12 % + 1 m, but never farther past the end line than the gap leaves the turn room
    room = b.planner.gap_m - b.cfg.turn.clearance_m - 0.5
    assert ev["travelled_m"] == pytest.approx(
        exp + min(exp * b.cfg.eof.plan_overrun_frac + b.cfg.eof.plan_overrun_m, room), abs=0.1)
    assert room < exp * b.cfg.eof.plan_overrun_frac + b.cfg.eof.plan_overrun_m  # the cap is what acts here


def test_follow_to_done_when_no_crop_is_left():
    mark_tested(NavState.FOLLOW, Event.FIELD_FINISHED)
    b = Bench().to_follow()
    b.nav.run_index = len(b.nav.runs) - 1  # the last planned run
    b.nav._begin_run(b.t)
    assert b.until(NavState.DONE, NO_CROP, max_steps=int(b.cfg.safety.done_no_crop_s / 0.05) + 5)
    assert b.step(NO_CROP).stop


def test_follow_to_stopped_when_no_crop_for_too_long():
    mark_tested(NavState.FOLLOW, Event.NO_CROP)
    b = Bench().to_follow()
    n = int(b.cfg.safety.no_crop_timeout_s / 0.05)
    for _ in range(n - 3):
        b.step(NO_CROP)
    assert b.nav.state is NavState.FOLLOW
    assert b.until(NavState.STOPPED, NO_CROP, max_steps=6)
    assert b.nav.stop_reason == "no_crop"


@pytest.mark.parametrize("event", list(FAULT_INPUTS))
def test_follow_faults_stop(event):
    mark_tested(NavState.FOLLOW, event)
    b = _bench_for(event)
    b.to_follow()
    cmd = _apply_fault(b, event)
    assert b.nav.state is NavState.STOPPED and cmd.stop and not cmd.cutter_on


# ---------------------------------------------------------------- END_OF_FIELD
def test_end_of_field_to_turn_right_after_the_overrun():
    mark_tested(NavState.END_OF_FIELD, Event.RUN_FINISHED)
    b = Bench().to_end_of_field()
    odo0 = b.nav.odo_m
    cmd = b.step(FIELD_END)
    assert cmd.cutter_on == b.cfg.eof.cut_during_overrun
    assert cmd.speed_mps == pytest.approx(b.cfg.drive.eof_speed_mps)
    assert b.until(NavState.TURN_RIGHT, FIELD_END, max_steps=400)
    assert b.nav.odo_m - odo0 == pytest.approx(b.cfg.eof.overrun_m, abs=0.03)
    assert b.nav.log.turns[-1]["inside"]


def test_end_of_field_to_done_on_the_last_run():
    mark_tested(NavState.END_OF_FIELD, Event.FIELD_FINISHED)
    b = Bench().to_follow()
    b.nav.run_index = len(b.nav.runs) - 1
    b.nav._begin_run(b.t)
    b.drive_to_end()
    assert b.until(NavState.END_OF_FIELD, FIELD_END, max_steps=40)
    assert b.until(NavState.DONE, FIELD_END, max_steps=400)


@pytest.mark.parametrize("event", list(FAULT_INPUTS))
def test_end_of_field_faults_stop(event):
    mark_tested(NavState.END_OF_FIELD, event)
    b = _bench_for(event)
    b.to_end_of_field()
    _apply_fault(b, event, FIELD_END)
    assert b.nav.state is NavState.STOPPED


# ---------------------------------------------------------------- TURN_RIGHT
def test_turn_right_to_follow_ends_on_the_next_run():
    mark_tested(NavState.TURN_RIGHT, Event.TURN_DONE)
    b = Bench().to_turn()
    start = b.nav.pose
    m = b.nav._turn.manoeuvre
    assert b.until(NavState.FOLLOW, FIELD_END, max_steps=4000)
    assert b.nav.run_index == 1
    # Where the segments ended on odometry (the pose is then re-anchored on the seen edge).
    end = Pose2D(*b.nav.log.turns[-1]["odometry_end"])
    # The manoeuvre's planned end, from the turn's start pose.
    c, s = math.cos(start.heading_rad), math.sin(start.heading_rad)
    ex = start.x_m + c * m.end_local.x_m - s * m.end_local.y_m
    ey = start.y_m + s * m.end_local.x_m + c * m.end_local.y_m
    assert math.hypot(end.x_m - ex, end.y_m - ey) < 0.05
    dh = (end.heading_rad - b.nav.runs[1].heading_rad + math.pi) % (2 * math.pi) - math.pi
    # Segments end early by speed x actuator delay (no delay on this ideal bench): < 2.5 deg.
    assert abs(math.degrees(dh)) < 2.5
    # Reverse segments never run the cutter.
    assert all(not sg.cutter_on for sg in m.segments if sg.distance_m < 0)


@pytest.mark.parametrize("event", list(FAULT_INPUTS))
def test_turn_right_faults_stop(event):
    mark_tested(NavState.TURN_RIGHT, event)
    b = _bench_for(event)
    b.to_turn()
    _apply_fault(b, event, FIELD_END)
    assert b.nav.state is NavState.STOPPED


def test_done_and_stopped_are_terminal_and_send_stop():
    b = Bench()
    b.nav.request_stop(0.0)
    for ev in Event:
        b.nav.fire(ev, 0.0)
    assert b.nav.state is NavState.STOPPED
    assert b.step(Obs()).stop


def test_zz_every_transition_has_a_test():
    # Runs last in this module (name order); each transition was exercised above.
    assert set(TRANSITIONS) <= TESTED, sorted((s.value, e.value) for s, e in set(TRANSITIONS) - TESTED)


def test_turn_manoeuvre_geometry_is_what_the_planner_promised():
    b = Bench().to_turn()
    m = b.nav._turn.manoeuvre
    p = b.nav.pose.__class__(0.0, 0.0, 0.0)
    for sg in m.segments:
        p = arc_step(p, sg.distance_m, math.tan(math.radians(sg.steer_deg)) / b.vp.wheelbase_m)
    assert (p.x_m, p.y_m) == pytest.approx((m.end_local.x_m, m.end_local.y_m), abs=0.002)


def test_turn_after_an_odometry_end_starts_from_the_expected_end_line():
    b = Bench().to_follow()
    assert b.until(NavState.END_OF_FIELD, Obs(), max_steps=2000)
    exp = b.nav.expected_run_m()
    assert b.until(NavState.TURN_RIGHT, Obs(), max_steps=400)
    tr = b.nav.log.turns[-1]
    # the bar passed the end line by (travelled - expected), not by the cue's fire offset
    want = b.vp.cutter_forward_m + exp - b.nav.travelled_m
    assert tr["end_ahead_m"] == pytest.approx(want, abs=0.02)
    assert tr["end_ahead_m"] < b.vp.cutter_forward_m - b.cfg.eof.fire_offset_m - 0.3


def test_each_run_is_followed_with_its_planned_overlap():
    # 30 x 8 m: the planner gives lap 1's south and north runs a 0.45 m overhang beyond the
    # field's edge; the edge follower holds it and the cue band stays 0.2 m inside the crop.
    b = Bench(length_m=30.0, width_m=8.0, spread=True)
    runs = b.planner.runs()
    assert runs[0].overlap_m == pytest.approx(0.45) and runs[1].overlap_m == pytest.approx(0.1)
    assert b.nav.edge.overlap_m == pytest.approx(0.45)
    assert b.nav.edge.target_offset_m == pytest.approx(0.1 - 0.45)
    assert b.nav._cue_band == pytest.approx((0.1 - 0.3 - 0.35, -1.1 + 0.15))
    b.to_follow().drive_to_end()
    assert b.until(NavState.TURN_RIGHT, FIELD_END, max_steps=400)
    assert b.nav.edge.overlap_m == pytest.approx(0.1)  # the turn aligns on run 1's edge
    assert b.nav._cue_band == pytest.approx((0.1 - 0.3, -1.1 + 0.15))
    # The demo field's runs all keep the configured overlap.
    assert Bench(length_m=20.0, width_m=12.0, spread=True).nav.edge.overlap_m == 0.1
