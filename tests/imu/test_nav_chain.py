"""The whole real-phone chain into the navigator: GnssLogger lines of a tilted phone -> parser ->
rate about the vertical -> replay source (means since the previous read) -> Navigator.step's
heading. The wheels claim straight (as a slipping turn might mislead them); the heading must
follow the phone."""

import math

import numpy as np
import pytest

from wheatnav.camera.model import CameraModel
from wheatnav.imu.gnsslogger import SensorSample, format_line
from wheatnav.imu.sources import LogYawRateSource
from wheatnav.imu.yaw import G_MPS2
from wheatnav.interfaces import ActuatorState, Odometry
from wheatnav.nav.config import load_nav_config
from wheatnav.nav.navigator import Navigator
from wheatnav.nav.planner import RectSpiralPlanner
from wheatnav.sim.vehicle import VehicleParams


def _turn_log(path, rate_dps=20.0, turn_s=4.5, hz=200.0):
    """1 s straight, a left turn at ``rate_dps``, 1 s straight; phone upright in a holder tilted
    30 deg back, gyro noise 0.2 deg/s, accelerometer noise 0.05 m/s^2 (seeded)."""
    rng = np.random.default_rng(3)
    c, s = math.cos(math.radians(30)), math.sin(math.radians(30))
    up = np.array([0.0, c, s])  # device-frame vertical
    lines = []
    for i in range(int((2.0 + turn_s) * hz)):
        t = i / hz
        r = math.radians(rate_dps) if 1.0 <= t < 1.0 + turn_s else 0.0
        ns = 7 * 10**9 + round(t * 1e9)
        a = up * G_MPS2 + rng.normal(0, 0.05, 3)
        w = up * r + rng.normal(0, math.radians(0.2), 3)
        lines.append(format_line(SensorSample("Accel", 1, ns, *a)))
        lines.append(format_line(SensorSample("Gyro", 1, ns + 500_000, *w)))
    path.write_bytes(b"".join(lines))


def _navigator():
    vp = VehicleParams()
    cfg = load_nav_config(None)
    planner = RectSpiralPlanner(20.0, 12.0, 2.0, vp, cfg.drive.overlap_m, cfg.turn.margin_m, cfg.turn.clearance_m)
    return Navigator(planner, vp, cfg, CameraModel(forward_m=0.5))


@pytest.mark.parametrize("tick_hz", [10.0, 3.0])
def test_navigator_heading_follows_the_phone_log(tmp_path, tick_hz):
    p = tmp_path / "turn.txt"
    _turn_log(p)
    clock = {"t": 0.0}
    src = LogYawRateSource(p, realtime=True, clock=lambda: clock["t"])
    nav = _navigator()
    h0 = nav.pose.heading_rad
    steps = int(6.5 * tick_hz) + 2
    for k in range(steps):
        t = k / tick_hz
        clock["t"] = t
        nav.step(t, None, None, Odometry(t, 0.5, 0.0), ActuatorState.READY, None, yaw_rate=src.read())
    turned = math.degrees(nav.pose.heading_rad - h0)
    assert turned == pytest.approx(90.0, abs=0.3)
    # The same run without the phone: the wheels' straight line.
    nav2 = _navigator()
    for k in range(steps):
        t = k / tick_hz
        nav2.step(t, None, None, Odometry(t, 0.5, 0.0), ActuatorState.READY, None)
    assert abs(math.degrees(nav2.pose.heading_rad - h0)) < 1e-9
