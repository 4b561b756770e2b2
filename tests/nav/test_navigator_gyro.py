"""Navigator with the phone gyroscope: heading from the yaw rate, bias learnt standing, turns by heading."""

from __future__ import annotations

import math

import pytest
from navhelpers import Bench

from wheatnav.camera.model import Pose2D
from wheatnav.interfaces import ActuatorState, Odometry, YawRate
from wheatnav.nav.navigator import NavState, _TurnExec
from wheatnav.nav.planner import Manoeuvre, Segment
from wheatnav.sim.gyro import GyroParams, SimGyro
from wheatnav.sim.vehicle import Vehicle, VehicleParams, arc_step


def _drive(nav, times, speed, steer, rate):
    """Step the navigator at ``times`` with the wheels at ``speed`` / ``steer`` and a gyro
    sample of ``rate`` deg/s (None: no sample) on every step."""
    for t in times:
        y = None if rate is None else YawRate(t, rate)
        nav.step(t, None, None, Odometry(t, speed, steer), ActuatorState.READY, None, yaw_rate=y)


def test_heading_is_integrated_from_the_yaw_rate_exactly():
    nav = Bench(12.0, 8.0).nav
    p0 = nav.pose
    # 1 s at 0.5 m/s, wheels straight, the gyroscope reading 9 deg/s: the pose follows the one
    # arc of 0.5 m that turns 9 deg (the wheels alone would have driven straight).
    _drive(nav, [0.1 * i for i in range(11)], 0.5, 0.0, 9.0)
    dth = math.radians(9.0)
    want = arc_step(p0, 0.5, dth / 0.5)
    assert nav.pose.heading_rad == pytest.approx(p0.heading_rad + dth, abs=1e-9)
    assert (nav.pose.x_m, nav.pose.y_m) == pytest.approx((want.x_m, want.y_m), abs=1e-9)
    assert nav.gyro_active()


def test_without_samples_the_heading_comes_from_the_wheels():
    nav = Bench(12.0, 8.0).nav
    h0 = nav.pose.heading_rad
    _drive(nav, [0.1 * i for i in range(11)], 0.5, 10.0, None)
    k = math.tan(math.radians(10.0)) / nav.vehicle.wheelbase_m
    assert nav.pose.heading_rad == pytest.approx(h0 + k * 0.5, abs=1e-9)
    assert not nav.gyro_active()
    # ... and the gyroscope's heading wins over the wheels' when it is there
    nav2 = Bench(12.0, 8.0).nav
    _drive(nav2, [0.1 * i for i in range(11)], 0.5, 10.0, 2.0)
    assert nav2.pose.heading_rad == pytest.approx(h0 + math.radians(2.0), abs=1e-9)
    # ... unless [gyro] is off
    nav3 = Bench(12.0, 8.0, **{"gyro.enabled": False}).nav
    _drive(nav3, [0.1 * i for i in range(11)], 0.5, 10.0, 2.0)
    assert nav3.pose.heading_rad == pytest.approx(h0 + k * 0.5, abs=1e-9)


def test_a_sample_turns_the_pose_over_the_time_since_the_previous_one_and_a_stale_gyro_gives_way():
    nav = Bench(12.0, 8.0).nav
    _drive(nav, [0.0, 0.1], 0.5, 0.0, 5.0)
    h = nav.pose.heading_rad
    # Ticks without a sample: nothing yet (the next sample is the mean rate since this one) ...
    _drive(nav, [0.2, 0.3], 0.5, 0.0, None)
    assert nav.pose.heading_rad == pytest.approx(h, abs=1e-12) and nav.gyro_active()
    # ... which turns the pose by its rate over the 0.3 s since the previous sample.
    nav.step(0.4, None, None, Odometry(0.4, 0.5, 0.0), ActuatorState.READY, None, yaw_rate=YawRate(0.4, 5.0))
    assert nav.pose.heading_rad == pytest.approx(h + math.radians(5.0) * 0.3, abs=1e-9)
    h2 = nav.pose.heading_rad
    # No sample for more than 0.5 s: the wheels' heading (here straight) ...
    _drive(nav, [0.5, 0.6, 0.7, 0.8, 0.95, 1.05], 0.5, 8.0, None)
    assert not nav.gyro_active()
    k = math.tan(math.radians(8.0)) / nav.vehicle.wheelbase_m
    assert nav.pose.heading_rad == pytest.approx(h2 + k * 0.5 * (1.05 - 0.8), abs=1e-9)  # from 0.8 (stale at 0.95)
    # ... and a sample after a gap longer than 0.5 s covers no tick of it: the wheels take that tick.
    h3 = nav.pose.heading_rad
    nav.step(1.15, None, None, Odometry(1.15, 0.5, 0.0), ActuatorState.READY, None, yaw_rate=YawRate(1.15, 30.0))
    assert nav.pose.heading_rad == pytest.approx(h3, abs=1e-9)
    nav.step(1.25, None, None, Odometry(1.25, 0.5, 0.0), ActuatorState.READY, None, yaw_rate=YawRate(1.25, 30.0))
    assert nav.pose.heading_rad == pytest.approx(h3 + math.radians(30.0) * 0.1, abs=1e-9)


def test_bias_is_learnt_while_standing_and_removed_when_moving():
    nav = Bench(12.0, 8.0).nav
    h0 = nav.pose.heading_rad
    # Standing 2 s with the gyroscope reading 0.3 deg/s: no rotation, the bias is that.
    _drive(nav, [0.1 * i for i in range(21)], 0.0, 0.0, 0.3)
    assert nav.pose.heading_rad == pytest.approx(h0, abs=1e-12)
    assert nav.gyro_bias_dps == pytest.approx(0.3, abs=1e-9)
    # Moving straight: the same reading is the bias, the heading stays.
    _drive(nav, [2.0 + 0.1 * i for i in range(1, 11)], 0.5, 0.0, 0.3)
    assert nav.pose.heading_rad == pytest.approx(h0, abs=1e-9)
    # Without bias learning the bias turns the pose (0.3 deg/s for 1 s of driving; standing still
    # the vehicle cannot turn either way).
    nav2 = Bench(12.0, 8.0, **{"gyro.bias_learn": False}).nav
    _drive(nav2, [0.1 * i for i in range(21)], 0.0, 0.0, 0.3)
    _drive(nav2, [2.0 + 0.1 * i for i in range(1, 11)], 0.5, 0.0, 0.3)
    assert nav2.gyro_bias_dps == 0.0
    assert nav2.pose.heading_rad == pytest.approx(h0 + math.radians(0.3), abs=1e-9)


def _arc_under_slip(turn_by_heading: bool) -> float:
    """A turn's one 90 deg arc (30 deg steering) driven by the navigator on a vehicle slipping
    10 %, with a perfect gyroscope: the vehicle's true heading change, degrees."""
    b = Bench(12.0, 8.0, **{"gyro.turn_by_heading": turn_by_heading})
    nav = b.nav
    vp = VehicleParams(slip=0.1)
    k = math.tan(math.radians(30.0)) / vp.wheelbase_m
    seg = Segment(30.0, (math.pi / 2) / k, False)
    veh = Vehicle(vp, Pose2D(2.0, 2.0, 0.0), seed=4)
    gyro = SimGyro(GyroParams(bias_dps=0, bias_walk_dps=0, noise_dps=0, scale_error=0), seed=4)
    nav.state = NavState.TURN_RIGHT
    nav._turn = _TurnExec(Manoeuvre((seg,), Pose2D(0, 0, 0), True, 0.0, "test"), segs=[seg])
    t, dt = 0.0, 0.05

    def tick(t):
        veh.command(nav.step(t, None, None, veh.odometry(), ActuatorState.READY, None, yaw_rate=gyro.read()))
        before = veh.pose
        veh.step(dt)
        gyro.sense(t + dt, veh.pose.heading_rad - before.heading_rad, dt)
        return t + dt

    while nav._turn is not None and nav._turn.index < 1 and t < 30.0:
        t = tick(t)
    for _ in range(20):  # the stop command's delay and the braking
        t = tick(t)
    assert nav.odo_scale == 1.0  # nothing learnt: the wheels' distance is the planned one
    return math.degrees(veh.pose.heading_rad)


def test_a_turn_arc_ends_on_the_gyro_heading_under_slip():
    by_wheels = _arc_under_slip(False)
    by_heading = _arc_under_slip(True)
    # By the wheels' distance the arc turns short by the slip (seed 4: ~6 %).
    assert by_wheels < 87.0
    # By the gyroscope's heading it ends within half a degree (braking after the stop command).
    assert by_heading == pytest.approx(90.0, abs=0.5)


def _after_aligned_turn(reanchor_heading: bool) -> tuple[float, float]:
    """A turn whose heading was corrected on vision (aligns) finishes with the gyroscope on:
    (odometry heading before, after) the turn's end, radians."""
    b = Bench(12.0, 8.0, **{"gyro.reanchor_heading": reanchor_heading})
    nav = b.nav
    _drive(nav, [0.0, 0.05], 0.0, 0.0, 0.0)
    nav.state = NavState.TURN_RIGHT
    nav.run_index = 0
    nxt = nav.runs[1]
    nav.pose = Pose2D(nav.pose.x_m, nav.pose.y_m, nxt.heading_rad + 0.01)
    tx = _TurnExec(Manoeuvre((), Pose2D(0, 0, 0), True, 0.0, "test"), segs=[])
    tx.aligns, tx.angles, tx.wait_t_s = 1, [5.0], -10.0  # the wait is over: the turn ends now
    nav._turn = tx
    h = nav.pose.heading_rad
    _drive(nav, [0.1], 0.0, 0.0, 0.0)
    assert nav.state is NavState.FOLLOW and nav.run_index == 1
    return h, nav.pose.heading_rad


def test_reanchor_heading_off_keeps_the_gyro_heading_after_a_vision_corrected_turn_on_sets_the_edge_angle():
    before, after = _after_aligned_turn(False)
    assert after == pytest.approx(before, abs=1e-12)
    # the session-4 rule (reanchor_heading): the heading from the new run's edge angle
    _, old = _after_aligned_turn(True)
    b = Bench(12.0, 8.0)
    assert old == pytest.approx(b.nav.runs[1].heading_rad - math.radians(5.0), abs=1e-9)


def test_gyro_follow_off_turns_the_pose_by_the_gyro_only_in_turns():
    b = Bench(12.0, 8.0, **{"gyro.follow": False})
    nav = b.nav
    h0 = nav.pose.heading_rad
    _drive(nav, [0.1 * i for i in range(11)], 0.5, 0.0, 9.0)  # not turning: the wheels (straight)
    assert nav.state is not NavState.TURN_RIGHT
    assert nav.pose.heading_rad == pytest.approx(h0, abs=1e-12)
    nav.state = NavState.TURN_RIGHT
    nav._turn = _TurnExec(Manoeuvre((), Pose2D(0, 0, 0), True, 0.0, "test"), segs=[Segment(0.0, 5.0, False)])
    h1 = nav.pose.heading_rad
    _drive(nav, [1.0 + 0.1 * i for i in range(1, 11)], 0.5, 0.0, 9.0)  # in the turn: the gyroscope
    assert nav.pose.heading_rad == pytest.approx(h1 + math.radians(9.0), abs=1e-9)
