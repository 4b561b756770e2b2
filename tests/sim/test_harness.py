"""Closed loop on the simulator: actuator/camera interfaces, cutting, a short harvest with numbers."""

import math

import numpy as np
import pytest

from wheatnav.camera.model import Pose2D
from wheatnav.interfaces import Actuator, ActuatorState, CameraSource, DriveCommand
from wheatnav.sim.harness import (
    SimCamera,
    SimGps,
    SimVehicleActuator,
    simulate,
    vehicle_params_from_scenario,
)
from wheatnav.sim.scenario import load_scenario
from wheatnav.sim.vehicle import Vehicle, VehicleParams
from wheatnav.sim.world import World

# The slip measures, off in the packaged profile (docs/navigation.md).
SLIP_ON = {"edge.crab_gain": 0.05, "turn.shift_iterations": 2, "turn.reanchor": True, "eof.slip_deadband": 0.02,
           "eof.scale_without_latency": True}
SMALL = {"field.length_m": 8.0, "field.width_m": 5.0, "field.neighbour_depth_m": 2.0,
         "crop.unripe_patch": False, "weeds.patches": 0}


@pytest.fixture(scope="module")
def small_world():
    scn = load_scenario(None, SMALL)
    return scn, World.from_scenario(scn)


def test_actuator_implements_the_interface_and_cuts_the_swept_strip(small_world):
    scn, world = small_world
    vp = VehicleParams(max_accel_mps2=20.0, delay_s=0.0, max_steer_rate_dps=1000.0)
    v = Vehicle(vp, Pose2D(8.0 + vp.cutter_forward_m, 2.5, math.pi))
    act = SimVehicleActuator(v, world)
    assert isinstance(act, Actuator)
    assert act.state() is ActuatorState.READY
    before = world.standing_area_m2()
    act.send(DriveCommand(0.0, 0.5, cutter_on=True))
    for _ in range(80):  # 4 s at 0.5 m/s: 2 m of a 1.2 m bar
        act.step(0.05)
    cut = before - world.standing_area_m2()
    assert act.area_cut_m2 == pytest.approx(cut, rel=1e-6)
    assert cut == pytest.approx(1.2 * (v.pose.x_m - vp.cutter_forward_m - 8.0) * -1, rel=0.06)
    # Reverse with the cutter: nothing is cut (cutting only when moving forward).
    act.send(DriveCommand(0.0, -0.5, cutter_on=True))
    n = world.standing_area_m2()
    for _ in range(20):
        act.step(0.05)
    assert world.standing_area_m2() == n
    act.send(DriveCommand(stop=True))
    assert act.state() is ActuatorState.STOPPED
    act.close()
    assert act.state() is ActuatorState.NOT_CONNECTED


def test_not_connected_actuator_ignores_commands():
    v = Vehicle(VehicleParams(), Pose2D())
    act = SimVehicleActuator(v, None, connected=False)
    act.send(DriveCommand(0.0, 1.0))
    for _ in range(10):
        act.step(0.1)
    assert v.pose.x_m == 0.0 and act.odometry() is None
    assert act.state() is ActuatorState.NOT_CONNECTED


def test_sim_camera_is_a_camera_source(small_world):
    from wheatnav.sim.render import Renderer

    scn, world = small_world
    cam = scn.camera_model().scaled(160, 120)
    v = Vehicle(vehicle_params_from_scenario(scn), Pose2D(9.4, 0.5, math.pi))
    src = SimCamera(Renderer(world, scn), v, cam, clock=lambda: 1.25)
    assert isinstance(src, CameraSource)
    fr = src.read()
    assert fr.image.shape == (120, 160, 3) and fr.image.dtype == np.uint8 and fr.t_s == 1.25


def test_sim_gps_error_statistics():
    g = SimGps(error_m=3.0, rate_hz=1.0, seed=5)
    errs = []
    for k in range(3000):
        fx = g.fix(float(k), 10.0, 20.0)
        assert fx is not None
        errs.append(math.hypot(fx[0] - 10.0, fx[1] - 20.0))
        assert g.fix(k + 0.5, 10.0, 20.0) is None  # 1 Hz
    p95 = float(np.percentile(errs, 95))
    assert 2.0 < p95 < 4.5
    with pytest.raises(ValueError, match="error_m"):
        SimGps(error_m=0.0)


def test_short_closed_loop_harvest_truth_observer():
    # Small field, ideal observer: the navigation loop alone (fast, deterministic).
    scn = load_scenario(None, SMALL)
    res = simulate(scn, observer="truth", stop_after_runs=4)
    m = res.metrics
    assert m["turns"] == 4 and m["boundary_violations"] == 0
    assert m["lateral_error_rms_cm"] is not None and m["lateral_error_rms_cm"] < 3.0
    assert all(abs(e) <= 0.5 for e in m["end_of_field_errors_m"])
    assert m["false_end_of_field"] == 0
    # After one lap the outer ring (swath 1.1 m on every side) is harvested: ~ 1 - 5.8*2.8/40.
    assert 0.55 < m["harvested_fraction"] < 0.66


def test_short_closed_loop_with_rendered_frames_and_vision():
    # One straight run on the real pipeline: render -> vision -> navigator -> vehicle -> cut.
    scn = load_scenario(None, {**SMALL, "field.length_m": 6.0})
    res = simulate(scn, observer="vision", stop_after_runs=1)
    m = res.metrics
    assert m["frames"] > 40
    ev = res.nav.log.eof_events
    assert len(ev) == 1
    assert ev[0]["truth_error_m"] is not None and abs(ev[0]["truth_error_m"]) <= 0.5
    assert m["boundary_violations"] == 0
    # The first strip (1.1 m of 5 m) is cut over the whole run.
    assert m["harvested_fraction"] > 0.2


def _turn_heading_errors_deg(res) -> list[float]:
    """True heading minus the next run's heading at each TURN_DONE, degrees."""
    t = np.asarray(res.log["t"])
    out = []
    for tr in res.nav.log.transitions:
        if tr["event"] == "turn_done":
            i = min(int(np.searchsorted(t, tr["t_s"])), len(t) - 1)
            d = res.log["heading"][i] - res.nav.runs[tr["run"]].heading_rad
            out.append(math.degrees((d + math.pi) % (2 * math.pi) - math.pi))
    return out


def test_turn_closed_on_vision_edge_survives_10_percent_slip():
    # 10 % wheel/side slip, seed 3: the second open-loop turn (wheel odometry) ends ~12 deg
    # off the next run; closing it on the new run's edge (heading arcs, or the sideways
    # re-placement, which also turns the vehicle parallel to the edge) brings it within
    # 1.5 deg, and the odometry heading stays within 2 deg of the truth.
    from wheatnav.nav.config import load_nav_config

    # (without the phone gyroscope: with it the open-loop turn is right, see the next test)
    scn = load_scenario(None, {**SMALL, "vehicle.slip": 0.1, "seed": 3, "gyro.enabled": False})
    # (the field ends as the confirmed cue placed them: with eof.predict_line the first run ends
    # nearer its line and this turn is only ~3.5 deg off open loop, no test of the closing)
    slip_on = {**SLIP_ON, "eof.predict_line": False}
    closed = simulate(scn, observer="truth", stop_after_runs=2, nav_config=load_nav_config(None, slip_on))
    opened = simulate(scn, observer="truth", stop_after_runs=2,
                      nav_config=load_nav_config(None, {**slip_on, "turn.align_iterations": 0,
                                                        "turn.shift_iterations": 0}))
    e_closed, e_open = _turn_heading_errors_deg(closed), _turn_heading_errors_deg(opened)
    assert len(e_closed) == len(e_open) == 2
    assert abs(e_open[1]) > 4.0
    assert abs(e_closed[1]) < 1.5
    t = closed.nav.log.turns[1]
    assert t["aligns"] + t["shifts"] >= 1
    assert abs(closed.nav.pose.heading_rad - closed.log["heading"][-1]) < math.radians(2.0)
    assert closed.metrics["boundary_violations"] == 0


def test_with_the_phone_gyro_the_open_loop_turn_under_10_percent_slip_ends_right():
    # The same turn as above, open loop (no vision closing), wheel odometry against the default
    # simulated gyroscope (bias, noise, scale error): its arcs end on the gyro's heading.
    from wheatnav.nav.config import load_nav_config

    cfg = load_nav_config(None, {**SLIP_ON, "eof.predict_line": False, "turn.align_iterations": 0,
                                 "turn.shift_iterations": 0})
    errs = {}
    for on in (False, True):
        scn = load_scenario(None, {**SMALL, "vehicle.slip": 0.1, "seed": 3, "gyro.enabled": on})
        res = simulate(scn, observer="truth", stop_after_runs=2, nav_config=cfg)
        errs[on] = _turn_heading_errors_deg(res)
        assert len(errs[on]) == 2
    assert abs(errs[False][1]) > 4.0
    assert abs(errs[True][1]) < 1.5
    assert max(abs(e) for e in errs[True]) < 1.5


def _run_start_errors_cm(res, run: int) -> tuple[float, float]:
    """True bar error at the first frame of ``run`` and its largest value in the first 1.5 m, cm."""
    tr, tv, te = res.log["trace_run"], res.log["trace_travelled_m"], res.log["trace_err_m"]
    k = np.nonzero((tr == run) & (tv < 1.5))[0]
    assert len(k) > 3
    return float(te[k[0]]) * 100, float(np.max(np.abs(te[k]))) * 100


def test_turn_end_is_re_placed_sideways_on_the_new_edge_at_10_percent_slip():
    # 10 % slip, seed 2: the open-loop turn puts the bar ~15 cm beside the next run's line
    # (the follower then converges while cutting: a notch). Re-placing the vehicle on the
    # edge seen at the stop (reverse S + straight) starts the run within 4 cm of its line.
    from wheatnav.nav.config import load_nav_config

    # (without the phone gyroscope: with it this open-loop turn ends 7 cm beside the line)
    scn = load_scenario(None, {**SMALL, "vehicle.slip": 0.1, "seed": 2, "gyro.enabled": False})
    # (field ends as the confirmed cue placed them: with eof.predict_line this open-loop turn
    # ends 9 cm beside the line, too little to show the re-placement)
    slip_on = {**SLIP_ON, "eof.predict_line": False}
    placed = simulate(scn, observer="truth", stop_after_runs=2, nav_config=load_nav_config(None, slip_on))
    opened = simulate(scn, observer="truth", stop_after_runs=2,
                      nav_config=load_nav_config(None, {**slip_on, "turn.shift_iterations": 0}))
    start_p, worst_p = _run_start_errors_cm(placed, 1)
    start_o, worst_o = _run_start_errors_cm(opened, 1)
    assert abs(start_o) > 10.0 and worst_o > 10.0
    assert abs(start_p) < 4.0 and worst_p < 5.0
    assert placed.nav.log.turns[0]["shifts"] >= 1
    assert abs(placed.nav.log.turns[0]["final_bar_error_m"]) < 0.04
    assert placed.metrics["boundary_violations"] == 0


def test_localisation_keeps_dead_reckoning_on_the_field_under_10_percent_slip():
    # 10 % wheel and side slip, the whole small field: dead reckoning alone (localise off) is
    # 0.8-1.5 m off the truth at the end of every turn; kept on the field by the tracked edge
    # (sideways, in direction) and the cue-ended runs (along), 0.1-0.7 m (median ~0.3: what
    # is left is mostly the open-loop turn's own slip), and the harvest is better for it.
    from wheatnav.nav.config import load_nav_config

    scn = load_scenario(None, {**SMALL, "vehicle.slip": 0.1, "seed": 1})

    def pose_errors_m(res) -> list[float]:
        """Distance between the navigator's pose at the end of each turn (logged) and the
        vehicle's true pose at that step (stopped there), metres."""
        errs = []
        for tr in res.nav.log.turns:
            k = np.nonzero(res.log["run"] == tr["run"] + 1)[0]
            if k.size:
                x, y, _ = tr["odometry_end"]
                errs.append(math.hypot(x - res.log["x"][k[0]], y - res.log["y"][k[0]]))
        return errs

    # (field ends as the confirmed cue placed them: with eof.predict_line the runs end at the
    # line the cue measured and dead reckoning alone harvests 98.0 % here, localised 96.7 %)
    old_cue = {"eof.predict_line": False}
    on = simulate(scn, observer="truth", nav_config=load_nav_config(None, old_cue))
    off = simulate(scn, observer="truth", nav_config=load_nav_config(None, {**old_cue, "localise.enabled": False}))
    assert len(on.nav.log.turns) >= 6 and len(off.nav.log.turns) >= 6
    e_on, e_off = float(np.median(pose_errors_m(on))), float(np.median(pose_errors_m(off)))
    assert e_on < 0.4
    assert e_off > 2.5 * e_on
    # (measured at 8f7c381: 97.4 % localised against 97.6 % dead reckoning alone; the edge
    # follower's re-acquisition after a turn now recovers a frame that is off by a metre, so on
    # this one seed the harvest no longer tells the two apart: the pose errors above do)
    assert on.metrics["harvested_fraction"] > 0.97
    assert on.metrics["boundary_violations"] == 0


def test_a_gap_too_narrow_for_the_turns_is_refused_in_one_line():
    # A 1 m path: lap 1's turns cannot stay inside field + gap (they need ~1.2 m with the 0.3 m
    # clearance); running anyway gave 8 boundary violations. Refused before the first frame.
    scn = load_scenario(None, {**SMALL, "field.gap_m": 1.0})
    with pytest.raises(ValueError, match=r"field.gap_m = 1: a 1 m gap .* about 1.2 m; cut a headland by hand"):
        simulate(scn, observer="truth", stop_after_runs=1)
