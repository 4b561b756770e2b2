"""Yaw rate about the vertical from a phone at any mounting: hand-built rotations with exact answers."""

import math

import numpy as np
import pytest

from wheatnav.imu.gnsslogger import SensorSample, format_line, read_sensor_bytes
from wheatnav.imu.yaw import (
    G_MPS2,
    GravityEstimator,
    YawParams,
    YawRateEstimator,
    tilt_deg,
    vertical_rate_dps,
    yaw_rates,
)

R10 = math.radians(10.0)  # a 10 deg/s left turn

# Rows: the device's x, y, z axes in vehicle coordinates (vehicle x forward, y left, z up).
FLAT = np.array([[0, -1, 0], [1, 0, 0], [0, 0, 1]], float)  # screen up, top forward
PORTRAIT = np.array([[0, -1, 0], [0, 0, 1], [-1, 0, 0]], float)  # upright, camera (-z) forward
UPSIDE_DOWN = np.array([[0, 1, 0], [1, 0, 0], [0, 0, -1]], float)  # screen down
LANDSCAPE = np.array([[0, 0, 1], [0, 1, 0], [-1, 0, 0]], float)  # on its side, x up, camera forward


def rot_x(deg):
    c, s = math.cos(math.radians(deg)), math.sin(math.radians(deg))
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def device(mount, v_vehicle):
    """A vehicle-frame vector in device coordinates."""
    return tuple(float(c) for c in mount @ np.asarray(v_vehicle, float))


@pytest.mark.parametrize("mount", [FLAT, PORTRAIT, UPSIDE_DOWN, LANDSCAPE], ids=["flat", "portrait", "down", "landscape"])
def test_vertical_rate_any_mount_exact(mount):
    up = device(mount, (0, 0, G_MPS2))
    assert vertical_rate_dps(device(mount, (0, 0, R10)), up) == pytest.approx(10.0, abs=1e-12)
    assert vertical_rate_dps(device(mount, (0, 0, -R10)), up) == pytest.approx(-10.0, abs=1e-12)
    # Roll and pitch rates of the body are not turns.
    assert vertical_rate_dps(device(mount, (0.3, -0.2, 0)), up) == pytest.approx(0.0, abs=1e-12)


def test_flat_phone_reads_the_z_axis_and_upside_down_flips_it():
    assert vertical_rate_dps((0.0, 0.0, R10), (0.0, 0.0, 9.81)) == pytest.approx(10.0, abs=1e-12)
    assert vertical_rate_dps((0.0, 0.0, R10), (0.0, 0.0, -9.81)) == pytest.approx(-10.0, abs=1e-12)
    assert vertical_rate_dps((0.0, R10, 0.0), (0.0, 9.81, 0.0)) == pytest.approx(10.0, abs=1e-12)


def test_tilted_30_degrees_exact():
    # Portrait holder pitched 30 deg back: up = (0, sin 30, cos 30)... in device coordinates.
    up = (0.0, G_MPS2 * 0.5, G_MPS2 * math.sqrt(3) / 2)
    w_turn = (0.0, R10 * 0.5, R10 * math.sqrt(3) / 2)
    assert vertical_rate_dps(w_turn, up) == pytest.approx(10.0, abs=1e-12)
    # Reading one axis would be wrong by cos 30 / cos 60: the projection is what makes it right.
    assert math.degrees(w_turn[2]) == pytest.approx(8.660, abs=1e-3)
    # A pitch rate about the tilted axis perpendicular to up adds nothing.
    w = (0.2, w_turn[1] + 0.1 * math.sqrt(3) / 2, w_turn[2] - 0.1 * 0.5)
    assert vertical_rate_dps(w, up) == pytest.approx(10.0, abs=1e-12)
    m = rot_x(30) @ PORTRAIT
    assert vertical_rate_dps(device(m, (0, 0, R10)), device(m, (0, 0, G_MPS2))) == pytest.approx(10.0, abs=1e-12)
    assert tilt_deg(device(PORTRAIT, (0, 0, 1)))["y"] == pytest.approx(0.0, abs=1e-9)


def test_vertical_rate_refuses_zero_up():
    with pytest.raises(ValueError, match="no length"):
        vertical_rate_dps((0.0, 0.0, 1.0), (0.0, 0.0, 0.0))


def log_of(mount, rate_radps, seconds=1.0, hz=200.0, accel_extra=(0, 0, 0), uncal=False):
    """GnssLogger lines of a phone on a vehicle turning at a constant rate."""
    lines = []
    for i in range(int(seconds * hz)):
        ns = 10**9 + int(i * 1e9 / hz)
        f = np.array(accel_extra, float) + (0, 0, G_MPS2)
        a = device(mount, f)
        w = device(mount, (0, 0, rate_radps))
        if uncal:
            drift = (0.001, -0.002, 0.003)
            lines.append(format_line(SensorSample("UncalAccel", 1, ns, *a, bias=(0.0, 0.0, 0.0))))
            lines.append(format_line(SensorSample("UncalGyro", 1, ns + 1000, *(np.add(w, drift)), bias=drift)))
        else:
            lines.append(format_line(SensorSample("Accel", 1, ns, *a)))
            lines.append(format_line(SensorSample("Gyro", 1, ns + 1000, *w)))
    return b"".join(lines)


@pytest.mark.parametrize("mount", [FLAT, PORTRAIT, rot_x(30) @ PORTRAIT, rot_x(-30) @ FLAT], ids=["flat", "portrait", "tilt30", "flat-30"])
def test_estimator_on_lines_exact(mount):
    records, _ = read_sensor_bytes(log_of(mount, R10))
    ys, est = yaw_rates(records)
    assert len(ys) == 200 and est.stats.gyro_before_gravity == 0
    assert max(abs(y.yaw_rate_dps - 10.0) for y in ys) < 1e-9
    assert ys[1].t_s - ys[0].t_s == pytest.approx(0.005, abs=1e-12)


def test_uncal_only_log_subtracts_the_phones_drift():
    records, _ = read_sensor_bytes(log_of(rot_x(30) @ PORTRAIT, -R10, uncal=True))
    ys, _ = yaw_rates(records)
    assert len(ys) == 200 and max(abs(y.yaw_rate_dps + 10.0) for y in ys) < 1e-9


def test_calibrated_and_uncal_together_count_once():
    # As GnssLogger writes them: each sample as UncalAccel, UncalGyro, then Accel, Gyro.
    cal = log_of(FLAT, R10, seconds=0.1).splitlines(keepends=True)
    unc = log_of(FLAT, R10, seconds=0.1, uncal=True).splitlines(keepends=True)
    data = b"".join(unc[i] + unc[i + 1] + cal[i] + cal[i + 1] for i in range(0, len(cal), 2))
    records, _ = read_sensor_bytes(data)
    ys, est = yaw_rates(records)
    # The first UncalGyro is used (no Gyro seen yet), its calibrated twin dropped as not newer,
    # and from then on every Uncal* record is a duplicate.
    assert len(ys) == 20 and est.stats.not_newer == 1
    assert est.stats.duplicates == {"UncalGyro": 19, "UncalAccel": 19}
    assert max(abs(y.yaw_rate_dps - 10.0) for y in ys) < 1e-9


def test_centripetal_pull_costs_under_a_tenth_of_a_percent():
    # 1 m/s at 20 deg/s: 0.35 m/s^2 sideways tilts the low-passed gravity by 2 deg.
    r = math.radians(20.0)
    records, _ = read_sensor_bytes(log_of(rot_x(30) @ PORTRAIT, r, seconds=5.0, accel_extra=(0, 1.0 * r, 0)))
    ys, _ = yaw_rates(records)
    err = abs(ys[-1].yaw_rate_dps - 20.0) / 20.0
    assert 3e-4 < err < 1e-3  # 1 - cos(2.04 deg) = 6.3e-4


def test_gravity_follows_a_fast_tilt_with_the_gyro():
    """The mount tilts 30 deg in 0.5 s: carried with the gyro, the estimate keeps up; the bare
    low-pass (tau 1 s) lags by over 10 deg."""
    results = {}
    for carry in (True, False):
        g = GravityEstimator(YawParams(carry_with_gyro=carry))
        w = math.radians(60.0)
        theta = 0.0
        for i in range(101):  # 200 Hz gyro, 100 Hz accel
            t = i * 0.005
            theta = min(w * t, math.radians(30.0))
            rate = w if w * t < math.radians(30.0) else 0.0
            if i % 2 == 0:
                g.accel(t, (0.0, G_MPS2 * math.sin(theta), G_MPS2 * math.cos(theta)))
            g.gyro(t, (rate, 0.0, 0.0))
        up = np.array(g.up) / np.linalg.norm(g.up)
        results[carry] = math.degrees(math.acos(np.clip(up @ (0, math.sin(theta), math.cos(theta)), -1, 1)))
    assert results[True] < 0.5
    assert results[False] > 10.0


def test_knocks_do_not_move_gravity():
    g = GravityEstimator()
    g.accel(0.0, (0.0, 0.0, 9.8))
    g.accel(0.01, (30.0, 0.0, 9.8))  # 3 g knock
    g.accel(0.02, (0.0, 0.0, 0.5))  # free fall
    assert g.up == (0.0, 0.0, 9.8) and g.rejected == 2


def test_gyro_before_any_accel_is_not_a_sample():
    est = YawRateEstimator()
    assert est.update(SensorSample("Gyro", 1, 10, 0.0, 0.0, 0.1)) is None
    assert est.stats.gyro_before_gravity == 1


PIXEL4 = "../shared/data/nmea/phone-gnsslogger/data/unit_test/google_decimeter_2021/Pixel4_GnssLog.txt"


def test_real_pixel4_log():
    """The Pixel 4 stood upright (y up, 6 deg off) in a car: the yaw rate is its y rate, not z."""
    with open(PIXEL4, "rb") as fh:
        records, stats = read_sensor_bytes(fh.read())
    ys, est = yaw_rates(records)
    assert stats.records["Gyro"] == 22 and stats.rejected_total == 0
    assert len(ys) == 21 and est.stats.gyro_before_gravity == 1
    tilt = tilt_deg(est.gravity.up)
    assert 5.0 < tilt["y"] < 7.0 and tilt["z"] > 80.0
    gyros = [r for r in records if r.kind == "Gyro"][1:]
    dy = [abs(y.yaw_rate_dps - math.degrees(g.y)) for y, g in zip(ys, gyros, strict=True)]
    dz = [abs(y.yaw_rate_dps - math.degrees(g.z)) for y, g in zip(ys, gyros, strict=True)]
    assert max(dy) < 0.5 and max(dz) > 2.0
    mean = sum(y.yaw_rate_dps for y in ys) / len(ys)
    assert -0.1 < mean < 0.05  # measured -0.023 deg/s over 49 ms


def _rz(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def _ry(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def _rx(a):
    return rot_x(math.degrees(a))


def _bumpy_turn(rock_deg, carry):
    """A 90 deg left turn (20 deg/s) between straights at 0.8 m/s, the body rocking in roll and
    pitch (``rock_deg`` at 2 Hz, 1 rad apart), the phone at a random mount with gyro and accel
    noise. Returns (integrated estimate, integrated true rate about the vertical, one-axis
    integral), degrees."""
    rng = np.random.default_rng(6)
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    mount = q if np.linalg.det(q) > 0 else -q  # device axes in vehicle coordinates (rows)
    hz, v = 200.0, 0.8
    n = int(8.5 * hz)
    t = np.arange(n) / hz
    yaw = np.radians(np.clip(t - 2.0, 0.0, 4.5) * 20.0)
    roll = np.radians(rock_deg) * np.sin(2 * np.pi * 2.0 * t)
    pitch = np.radians(rock_deg) * np.sin(2 * np.pi * 2.0 * t + 1.0)
    rot = [_rz(a) @ _ry(b) @ _rx(c) for a, b, c in zip(yaw, pitch, roll, strict=True)]  # vehicle -> world
    lines, true_rate = [], []
    for i in range(1, n - 1):
        # Body rate from the rotation's derivative (R^T dR/dt is the skew matrix of omega).
        omega = rot[i].T @ (rot[i + 1] - rot[i - 1]) * (hz / 2)
        w_body = np.array([omega[2, 1], omega[0, 2], omega[1, 0]])
        true_rate.append(math.degrees((rot[i] @ w_body)[2]))
        yaw_rate = (yaw[i + 1] - yaw[i - 1]) * hz / 2
        a_world = np.array([-math.sin(yaw[i]), math.cos(yaw[i]), 0.0]) * v * yaw_rate + (0, 0, G_MPS2)
        f_dev = mount @ (rot[i].T @ a_world) + rng.normal(0, 0.05, 3)
        w_dev = mount @ w_body + rng.normal(0, math.radians(0.2), 3)
        ns = 10**9 + round(t[i] * 1e9)
        lines.append(format_line(SensorSample("Accel", 1, ns, *f_dev)))
        lines.append(format_line(SensorSample("Gyro", 1, ns, *w_dev)))
    records, _ = read_sensor_bytes(b"".join(lines))
    ys, _ = yaw_rates(records, YawParams(carry_with_gyro=carry))
    rr = np.array([y.yaw_rate_dps for y in ys])
    est = float(np.sum(0.5 * (rr[1:] + rr[:-1])) / hz)
    tr = np.array(true_rate)
    truth = float(np.sum(0.5 * (tr[1:] + tr[:-1])) / hz)
    up = mount @ (0, 0, 1)
    k = int(np.argmax(np.abs(up)))
    one_axis = float(np.degrees(np.sum([math.copysign(r.xyz[k], up[k]) for r in records if r.kind == "Gyro"])) / hz)
    return est, truth, one_axis


def test_90_degree_turn_any_mount_with_noise():
    est, truth, one_axis = _bumpy_turn(0.0, carry=True)
    assert abs(truth - 90.0) < 0.05 and abs(est - 90.0) < 0.3
    assert abs(one_axis - 90.0) > 5.0  # the device axis nearest the vertical alone misses by its tilt


def test_rocking_body_needs_gravity_carried_with_the_gyro():
    """Rocking +-3 deg at 2 Hz: the rate about the (moving) vertical is followed only when the
    gravity estimate turns with the gyro; the bare 1 s low-pass projects on a stale vertical.
    (The vertical rate's integral here is 82.9 deg, not 90: coning, see docs/imu.md.)"""
    est, truth, _ = _bumpy_turn(3.0, carry=True)
    assert 82.0 < truth < 84.0 and abs(est - truth) < 0.5
    est_lp, _, _ = _bumpy_turn(3.0, carry=False)
    assert abs(est_lp - truth) > 5.0
