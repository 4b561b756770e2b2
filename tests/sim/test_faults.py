"""Injected faults in the closed loop ([faults] scenario keys): the vehicle must end standing
with the cutter off within a bound computed from the config, and the metrics name the fault.

Bound (fault at t0, vehicle at speed v, actuator delay d, acceleration a, control tick dt):
detection by t0 + detect + dt (camera_timeout_s; frozen_frames - 1 frame periods; link_lost_s),
then the stop command acts d later and braking takes v / a: stopped within
detect + 2 dt + d + v / a seconds and v * (detect + 2 dt + d) + v**2 / (2 a) metres. For the lost
link the firmware watchdog (watchdog_s) stops the motors on its own, before the navigator knows.
"""

import math

import numpy as np
import pytest

from wheatnav.camera.digest import frame_digest
from wheatnav.camera.model import Pose2D
from wheatnav.interfaces import ActuatorState, DriveCommand
from wheatnav.nav.config import load_nav_config
from wheatnav.sim.harness import (
    SimCamera,
    SimVehicleActuator,
    TruthObservation,
    simulate,
    truth_frame_digest,
    vehicle_params_from_scenario,
)
from wheatnav.sim.scenario import load_scenario
from wheatnav.sim.vehicle import Vehicle, VehicleParams

SMALL = {"field.length_m": 8.0, "field.width_m": 5.0, "field.neighbour_depth_m": 2.0,
         "crop.unripe_patch": False, "weeds.patches": 0}
FAULT_AT_S = 4.0  # mid-run on the first run (the vehicle is at full speed by then)


def _detect_s(cfg, scn, kind: str) -> float:
    sc = cfg.safety
    if kind == "camera_stall_at_s":
        return sc.camera_timeout_s
    if kind == "camera_frozen_at_s":
        return (sc.frozen_frames - 1) / float(scn.nav.fps)
    return min(sc.link_lost_s, float(scn.faults.watchdog_s))


def _check_bounds(res, scn, cfg, kind: str, speed: float):
    vp = vehicle_params_from_scenario(scn)
    dt = 1.0 / float(scn.nav.control_hz)
    f = res.metrics["fault"]
    reason = "actuator_fault" if kind == "actuator_lost_at_s" else "camera_fault"
    assert res.metrics["final_state"] == "stopped" and res.metrics["stop_reason"] == reason
    assert f["detected_as"] == reason
    nav_detect = cfg.safety.link_lost_s if kind == "actuator_lost_at_s" else _detect_s(cfg, scn, kind)
    assert 0.0 < f["detected_after_s"] <= nav_detect + 2 * dt + 1e-6
    act = _detect_s(cfg, scn, kind) + 2 * dt + vp.delay_s
    t_bound = act + speed / vp.max_accel_mps2
    d_bound = speed * act + speed ** 2 / (2 * vp.max_accel_mps2)
    assert f["stopped_after_s"] is not None and f["stopped_after_s"] <= t_bound + 1e-6
    assert f["cutter_on_after_s"] <= act + 1e-6
    assert f["distance_after_m"] <= d_bound + 1e-3
    # ... and it did drive before the fault (the bound is not met by standing still).
    assert f["distance_after_m"] > 0.3 * speed
    return f


@pytest.mark.parametrize("speed", [0.6, 1.0])
@pytest.mark.parametrize("kind", ["camera_stall_at_s", "camera_frozen_at_s", "actuator_lost_at_s"])
def test_fault_stops_vehicle_and_cutter_within_bound_truth(kind, speed):
    scn = load_scenario(None, {**SMALL, f"faults.{kind}": FAULT_AT_S})
    cfg = load_nav_config(None, {"drive.speed_mps": speed})
    res = simulate(scn, observer="truth", max_sim_s=FAULT_AT_S + 8.0, nav_config=cfg)
    _check_bounds(res, scn, cfg, kind, speed)


@pytest.mark.parametrize("kind", ["camera_stall_at_s", "camera_frozen_at_s"])
def test_camera_fault_with_rendered_frames_and_vision(kind):
    """The real frame path: rendered frames, their digest, vision."""
    scn = load_scenario(None, {**SMALL, "field.length_m": 6.0, f"faults.{kind}": 3.0})
    cfg = load_nav_config(None)
    res = simulate(scn, observer="vision", max_sim_s=9.0, nav_config=cfg)
    f = _check_bounds(res, scn, cfg, kind, cfg.drive.speed_mps)
    assert f["distance_after_m"] <= 0.9  # at the default 0.6 m/s


def test_no_fault_no_stop_and_no_fault_metrics():
    scn = load_scenario(None, SMALL)
    assert (scn.faults.camera_stall_at_s, scn.faults.camera_frozen_at_s, scn.faults.actuator_lost_at_s) == (-1,) * 3
    res = simulate(scn, observer="truth", max_sim_s=12.0)
    assert res.metrics["final_state"] == "follow" and "fault" not in res.metrics


def test_sim_camera_stall_and_frozen_frames():
    from wheatnav.sim.render import Renderer
    from wheatnav.sim.world import World

    scn = load_scenario(None, SMALL)
    world = World.from_scenario(scn)
    cam = scn.camera_model().scaled(160, 120)
    v = Vehicle(vehicle_params_from_scenario(scn), Pose2D(9.4, 0.5, math.pi))
    now = [0.0]
    src = SimCamera(Renderer(world, scn), v, cam, clock=lambda: now[0], stall_at_s=3.0, frozen_at_s=1.0)
    a = src.read()
    now[0] = 0.5
    b = src.read()  # same pose, next frame: sensor noise differs
    assert frame_digest(a.image) != frame_digest(b.image)
    now[0] = 1.0
    c = src.read()
    now[0] = 2.0
    d = src.read()
    assert c.t_s == 1.0 and d.t_s == 2.0
    assert np.array_equal(c.image, b.image) and np.array_equal(d.image, b.image)
    assert frame_digest(d.image) == frame_digest(b.image)
    now[0] = 3.0
    assert src.read() is None


def test_lost_link_actuator_watchdog_stops_motors_and_cutter():
    vp = VehicleParams()
    v = Vehicle(vp, Pose2D())
    act = SimVehicleActuator(v, None)
    act.send(DriveCommand(0.0, 1.0, cutter_on=True))
    for _ in range(40):
        act.step(0.05)
    assert v.state.speed_mps == pytest.approx(1.0) and v.cutter_on
    act.lose_link(0.25)
    assert act.state() is ActuatorState.NOT_CONNECTED and act.odometry() is None
    act.send(DriveCommand(0.0, 1.0, cutter_on=True))  # lost
    x0 = v.pose.x_m
    n = 0
    while v.state.speed_mps > 1e-3 or v.cutter_on:
        act.step(0.05)
        n += 1
    # watchdog 0.25 s + delay 0.1 s + braking 1 s
    assert n * 0.05 <= 0.25 + vp.delay_s + 1.0 / vp.max_accel_mps2 + 0.1
    assert v.pose.x_m - x0 <= 0.35 + 0.5 + 0.06


def test_frame_digest_exact():
    img = np.zeros((480, 640, 3), np.uint8)
    d0 = frame_digest(img)
    assert frame_digest(img.copy()) == d0
    img2 = np.zeros_like(img)
    img2[20, 30, 2] = 1  # row 20 and col 30 are multiples of the 10-pixel strides: sampled
    assert frame_digest(img2) != d0
    assert frame_digest(np.zeros((480, 640), np.uint8)) != d0  # shape is part of the digest
    with pytest.raises(ValueError, match="shape"):
        frame_digest(np.zeros((0, 4), np.uint8))


def test_frame_period_longer_than_camera_timeout_is_rejected():
    scn = load_scenario(None, {**SMALL, "nav.fps": 0.8})
    with pytest.raises(ValueError, match="camera_timeout_s"):
        simulate(scn, observer="truth", max_sim_s=2.0)


def test_noise_free_rendered_camera_standing_still_is_not_frozen():
    """effects.noise = 0 renders bit-identical frames while the vehicle stands (at the turn's
    stop): without sensor noise the simulator gives no digest, so no false frozen stop."""
    scn = load_scenario(None, {**SMALL, "field.length_m": 6.0, "effects.noise": 0.0})
    cfg = load_nav_config(None, {"safety.frozen_frames": 3})
    res = simulate(scn, observer="vision", stop_after_runs=1, nav_config=cfg)
    assert res.metrics["stop_reason"] is None and res.metrics["turns"] == 1


def test_truth_frames_with_nothing_in_view_are_not_frozen():
    """The ground-truth observer has no image: with nothing in view its observations are all
    equal, and digesting them alone stopped truth runs with a false frozen-camera fault (under
    slip, when the vehicle looks off the crop for 6 frames). The frame's number makes each
    frame's digest its own; the same frame repeated keeps its digest."""
    empty = TruthObservation(False, 0.0, 0.0, None, None, None, None, None, False)
    digests = {truth_frame_digest(empty, n) for n in range(100)}
    assert len(digests) == 100
    assert truth_frame_digest(empty, 7) == truth_frame_digest(empty, 7)
    cfg = load_nav_config(None)
    assert cfg.safety.frozen_frames == 6      # the check the repeats would have tripped
