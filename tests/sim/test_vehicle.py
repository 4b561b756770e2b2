"""Vehicle model: exact arcs, limits, delay, slip bounds, determinism, cutter geometry."""

import math

import numpy as np
import pytest

from wheatnav.camera.model import Pose2D
from wheatnav.interfaces import DriveCommand
from wheatnav.sim.vehicle import (
    Vehicle,
    VehicleParams,
    arc_step,
    cutter_segment,
    footprint,
    local_to_world,
    swept_cutter,
    world_to_local,
)

FAST = dict(max_steer_rate_dps=1000.0, max_accel_mps2=20.0, delay_s=0.0)


def test_arc_step_quarter_circle_is_exact():
    R = 2.0
    p = arc_step(Pose2D(0.0, 0.0, 0.0), R * math.pi / 2, 1.0 / R)
    assert p.x_m == pytest.approx(R, abs=1e-12)
    assert p.y_m == pytest.approx(R, abs=1e-12)
    assert p.heading_rad == pytest.approx(math.pi / 2)
    # Reverse retraces the same circle.
    q = arc_step(p, -R * math.pi / 2, 1.0 / R)
    assert (q.x_m, q.y_m, q.heading_rad) == pytest.approx((0.0, 0.0, 0.0), abs=1e-12)


def test_arc_step_straight():
    p = arc_step(Pose2D(1.0, 2.0, math.pi), 3.0, 0.0)
    assert (p.x_m, p.y_m) == pytest.approx((-2.0, 2.0))


def test_vehicle_drives_the_turning_circle_of_its_steering_angle():
    vp = VehicleParams(**FAST)
    v = Vehicle(vp, Pose2D(0, 0, 0))
    delta = 30.0
    R = vp.wheelbase_m / math.tan(math.radians(delta))
    v.command(DriveCommand(delta, 0.0))
    v.step(0.2)  # steering settles before moving
    v.command(DriveCommand(delta, 0.5))
    xs, ys = [], []
    for _ in range(400):
        v.step(0.02)
        xs.append(v.pose.x_m)
        ys.append(v.pose.y_m)
    r = np.hypot(np.array(xs), np.array(ys) - R)
    # Acceleration is finite but steering constant: every point lies on the circle (mm).
    assert np.max(np.abs(r - R)) < 1e-3


def test_steering_rate_and_speed_limits():
    vp = VehicleParams(max_steer_rate_dps=90.0, max_speed_mps=1.0, max_accel_mps2=0.5, delay_s=0.0)
    v = Vehicle(vp, Pose2D())
    v.command(DriveCommand(35.0, 5.0))
    v.step(0.1)
    assert v.state.steer_deg == pytest.approx(9.0)
    assert v.state.speed_mps == pytest.approx(0.05)
    for _ in range(100):
        v.step(0.1)
    assert v.state.steer_deg == pytest.approx(35.0)
    assert v.state.speed_mps == pytest.approx(1.0)
    v.command(DriveCommand(80.0, 1.0))
    for _ in range(20):
        v.step(0.1)
    assert v.state.steer_deg == pytest.approx(vp.max_steer_deg)


def test_actuator_delay():
    vp = VehicleParams(delay_s=0.3, max_accel_mps2=20.0)
    v = Vehicle(vp, Pose2D())
    v.command(DriveCommand(0.0, 1.0))
    for _ in range(5):  # 0.25 s < delay
        v.step(0.05)
    assert v.pose.x_m == 0.0 and v.state.speed_mps == 0.0
    for _ in range(4):
        v.step(0.05)
    assert v.state.speed_mps > 0.5


@pytest.mark.parametrize("slip", [0.05, 0.1])
def test_slip_bounds(slip):
    vp = VehicleParams(slip=slip, **FAST)
    v = Vehicle(vp, Pose2D(), seed=3)
    v.command(DriveCommand(0.0, 1.0))
    lat_rates, ratios = [], []
    prev = v.pose
    v.step(0.05)
    for _ in range(2000):
        prev = v.pose
        v.step(0.05)
        f, lat = world_to_local(prev, v.pose.x_m, v.pose.y_m)
        ratios.append(float(f) / 0.05)  # ground speed / wheel speed (1 m/s)
        lat_rates.append(float(lat) / 0.05)
    ratios = np.array(ratios)
    lat_rates = np.array(lat_rates)
    assert ratios.min() >= 1.0 - slip - 1e-9 and ratios.max() <= 1.0 + 1e-9
    assert np.abs(lat_rates).max() <= slip + 1e-9
    assert ratios.mean() < 1.0 - 0.2 * slip  # slip really happens
    assert np.abs(lat_rates).mean() > 0.1 * slip


def test_no_slip_odometry_matches_ground():
    v = Vehicle(VehicleParams(**FAST), Pose2D())
    v.command(DriveCommand(0.0, 0.8))
    for _ in range(200):
        v.step(0.05)
    assert v.pose.x_m == pytest.approx(v.state.odometer_m, abs=1e-9)
    assert v.pose.y_m == 0.0


def test_slip_is_seeded():
    def path(seed):
        v = Vehicle(VehicleParams(slip=0.1, **FAST), Pose2D(), seed=seed)
        v.command(DriveCommand(5.0, 1.0))
        for _ in range(300):
            v.step(0.05)
        return v.pose

    assert path(1) == path(1)
    assert path(1) != path(2)


def test_cutter_and_footprint_geometry():
    vp = VehicleParams(cutter_width_m=1.2, cutter_forward_m=1.4, cutter_left_m=0.0)
    bar = cutter_segment(vp, Pose2D(10.0, 5.0, math.pi))  # heading west: left is south
    assert bar[0] == pytest.approx([8.6, 4.4])
    assert bar[1] == pytest.approx([8.6, 5.6])
    fp = footprint(vp, Pose2D(0, 0, 0))
    assert fp.area == pytest.approx(vp.length_m * vp.width_m)
    assert fp.bounds == pytest.approx((-vp.rear_overhang_m, -0.5, vp.length_m - vp.rear_overhang_m, 0.5))
    sw = swept_cutter(vp, Pose2D(0, 0, 0), Pose2D(0.5, 0, 0), depth_m=0.0)
    assert sw.area == pytest.approx(0.6, rel=1e-9)


def test_local_world_round_trip():
    pose = Pose2D(3.0, -2.0, 0.7)
    f = np.array([0.0, 1.0, -2.5])
    lft = np.array([0.5, -1.0, 2.0])
    x, y = local_to_world(pose, f, lft)
    f2, l2 = world_to_local(pose, x, y)
    assert f2 == pytest.approx(f) and l2 == pytest.approx(lft)


def test_bad_params_raise_naming_the_key():
    with pytest.raises(ValueError, match="slip"):
        VehicleParams(slip=0.2)
    with pytest.raises(ValueError, match="dt"):
        Vehicle(VehicleParams(), Pose2D()).step(0.0)
