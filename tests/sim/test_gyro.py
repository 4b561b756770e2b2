"""The simulated phone gyroscope: determinism, error statistics, a 90 deg turn under slip, scenario keys."""

from __future__ import annotations

import math

import numpy as np
import pytest

from wheatnav.camera.model import Pose2D
from wheatnav.interfaces import DriveCommand, YawRateSource
from wheatnav.sim.gyro import GyroParams, SimGyro
from wheatnav.sim.scenario import ScenarioError, load_scenario
from wheatnav.sim.vehicle import Vehicle, VehicleParams


def _samples(g: SimGyro, n: int, rate_dps: float = 0.0, dt: float = 0.05) -> np.ndarray:
    out = []
    for i in range(n):
        g.sense((i + 1) * dt, math.radians(rate_dps) * dt, dt)
        out.append(g.read().yaw_rate_dps)
    return np.asarray(out)


def test_same_seed_same_samples_other_seed_other_samples():
    a, b, c = (SimGyro(GyroParams(), seed=s) for s in (5, 5, 6))
    sa, sb, sc = (_samples(g, 200, 12.0) for g in (a, b, c))
    assert sa.tobytes() == sb.tobytes()
    assert np.abs(sa - sc).max() > 0.05
    assert isinstance(a, YawRateSource)


def test_read_gives_each_sample_once_and_none_when_off():
    g = SimGyro(GyroParams(), seed=1)
    assert g.read() is None
    s = g.sense(0.05, 0.0, 0.05)
    assert g.read() == s and g.read() is None
    off = SimGyro(GyroParams(enabled=False), seed=1)
    assert off.sense(0.05, 0.1, 0.05) is None and off.read() is None


def test_bias_and_scale_spread_over_seeds_match_the_figures():
    p = GyroParams(bias_dps=0.05, scale_error=0.005)
    gs = [SimGyro(p, seed=s) for s in range(600)]
    bias = np.array([g.bias_dps for g in gs])
    scale = np.array([g.scale - 1.0 for g in gs])
    assert np.std(bias) == pytest.approx(0.05, rel=0.1)
    assert abs(np.mean(bias)) < 0.006
    assert np.std(scale) == pytest.approx(0.005, rel=0.1)


def test_white_noise_and_bias_of_a_still_gyro():
    # Standing: the samples scatter by noise_dps about the run's bias.
    g = SimGyro(GyroParams(bias_dps=0.05, bias_walk_dps=0.0, noise_dps=0.2), seed=3)
    s = _samples(g, 20000)
    assert np.std(s) == pytest.approx(0.2, rel=0.03)
    assert np.mean(s) == pytest.approx(g.bias_dps, abs=0.006)


def test_bias_random_walk_per_minute():
    p = GyroParams(bias_dps=0.0, bias_walk_dps=0.005, noise_dps=0.0, scale_error=0.0)
    drift = []
    for seed in range(300):
        g = SimGyro(p, seed=seed)
        _samples(g, 1200)  # 60 s at 20 Hz
        drift.append(g.bias_dps)
    assert np.std(drift) == pytest.approx(0.005, rel=0.12)


def test_perfect_gyro_reads_the_true_rate_and_the_scale_error_scales_it():
    perfect = SimGyro(GyroParams(bias_dps=0, bias_walk_dps=0, noise_dps=0, scale_error=0), seed=2)
    assert _samples(perfect, 5, 12.5) == pytest.approx([12.5] * 5, abs=1e-12)
    g = SimGyro(GyroParams(bias_dps=0, bias_walk_dps=0, noise_dps=0, scale_error=0.01), seed=2)
    assert _samples(g, 3, 10.0) == pytest.approx([10.0 * g.scale] * 3, abs=1e-12)
    assert g.scale != 1.0


def _turn_90(seed: int, gyro: GyroParams) -> tuple[float, float, float, SimGyro, float]:
    """Drive a 90 deg arc by the wheels (30 deg steering) at 10 % slip: (true, wheel, gyro)
    heading change in degrees, the gyroscope and the time taken."""
    vp = VehicleParams(slip=0.1, delay_s=0.0, max_steer_rate_dps=1000.0, max_accel_mps2=20.0)
    v = Vehicle(vp, Pose2D(0.0, 0.0, 0.0), seed=seed)
    g = SimGyro(gyro, seed=seed)
    k = math.tan(math.radians(30.0)) / vp.wheelbase_m
    v.command(DriveCommand(30.0, 0.4))
    wheel = integ = 0.0
    dt = 0.05
    while v.state.odometer_m < (math.pi / 2) / k:
        before, odo0 = v.pose, v.state.odometer_m
        v.step(dt)
        g.sense(v.state.t_s, v.pose.heading_rad - before.heading_rad, dt)
        wheel += k * (v.state.odometer_m - odo0)
        integ += math.radians(g.read().yaw_rate_dps) * dt
    return (math.degrees(v.pose.heading_rad), math.degrees(wheel), math.degrees(integ), g, v.state.t_s)


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_a_90_deg_turn_under_10_percent_slip_with_and_without_the_gyro(seed):
    true, wheel, gyro, g, t = _turn_90(seed, GyroParams())
    # The wheels over-read by 2.5-6.5 % on these seeds: a turn read from them is 2-6 deg off.
    assert 2.0 < wheel - true < 7.0
    # The gyroscope's error is its scale error, bias and noise (these seeds draw 1-2 sigma
    # scale errors: 0.5-1.2 %): < 2 deg, and under half the wheels'.
    bound = abs(g.scale - 1.0) * abs(true) + (abs(g.bias_dps) + 0.01) * t + 0.3
    assert abs(gyro - true) < bound < 2.0
    assert abs(gyro - true) < 0.5 * (wheel - true)
    # A perfect gyroscope is exact.
    true_p, _, gyro_p, _, _ = _turn_90(seed, GyroParams(bias_dps=0, bias_walk_dps=0, noise_dps=0, scale_error=0))
    assert gyro_p == pytest.approx(true_p, abs=1e-9)


@pytest.mark.parametrize("key,value", [("gyro.bias_dps", -0.1), ("gyro.noise_dps", 50.0),
                                       ("gyro.scale_error", 0.5), ("gyro.bias_walk_dps", "x"),
                                       ("gyro.enabled", "yes")])
def test_bad_gyro_keys_are_one_line_errors_naming_the_key(key, value):
    with pytest.raises(ScenarioError) as ei:
        load_scenario(None, {key: value})
    msg = str(ei.value)
    assert key in msg and "\n" not in msg


def test_gyro_scenario_keys_default_on_with_the_realistic_figures():
    scn = load_scenario(None)
    p = GyroParams.from_section(scn.gyro)
    assert p == GyroParams() and p.enabled
    assert (p.bias_dps, p.noise_dps, p.scale_error) == (0.05, 0.2, 0.005)
    off = GyroParams.from_section(load_scenario(None, {"gyro.enabled": False}).gyro)
    assert not off.enabled
    with pytest.raises(ValueError, match="gyro.noise_dps"):
        GyroParams(noise_dps=-1.0)
