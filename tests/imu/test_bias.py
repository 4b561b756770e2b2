"""Zero-rate bias: averaged over standstills after settling, subtracted afterwards."""

import pytest

from wheatnav.imu.bias import BiasParams, ZeroRateBias
from wheatnav.interfaces import YawRate

HZ = 100.0


def feed(bias, rates_and_still, t0=0.0):
    """Feed (rate, stationary) pairs at 100 Hz; returns the corrected samples."""
    return [bias.update(YawRate(t0 + i / HZ, r), s) for i, (r, s) in enumerate(rates_and_still)]


def test_standstill_mean_becomes_the_bias_and_is_subtracted():
    b = ZeroRateBias(BiasParams(settle_s=0.5, min_duration_s=1.0))
    # 3 s standing: bias 0.05 deg/s plus +-0.2 deg/s noise that cancels pairwise.
    still = [(0.05 + (0.2 if i % 2 else -0.2), True) for i in range(300)]
    out = feed(b, still)
    assert out[0].yaw_rate_dps == pytest.approx(0.05 - 0.2)  # nothing known yet: raw
    moving = feed(b, [(10.05, False)] * 10, t0=3.0)
    assert b.bias_dps == pytest.approx(0.05, abs=2e-3) and b.updates == 1
    assert moving[-1].yaw_rate_dps == pytest.approx(10.0, abs=2e-3)


def test_settling_time_excludes_the_rock_after_stopping():
    b = ZeroRateBias(BiasParams(settle_s=0.5, min_duration_s=1.0))
    rock = [(3.0, True)] * 50  # 0.5 s of the body rocking at 3 deg/s as the wheels stop
    feed(b, rock + [(0.08, True)] * 200)
    feed(b, [(0.0, False)], t0=2.5)
    assert b.bias_dps == pytest.approx(0.08, abs=1e-9)
    b0 = ZeroRateBias(BiasParams(settle_s=0.0, min_duration_s=1.0))
    feed(b0, rock + [(0.08, True)] * 200)
    assert b0.bias_dps > 0.5  # without settling the rock would be bias


def test_short_standstill_keeps_the_previous_estimate():
    b = ZeroRateBias(BiasParams(settle_s=0.2, min_duration_s=1.0), initial_dps=0.03)
    feed(b, [(0.5, True)] * 100)  # 1 s standing, 0.8 s usable < 1 s
    feed(b, [(0.0, False)], t0=1.0)
    assert b.bias_dps == 0.03 and b.updates == 0


def test_implausible_standstill_is_rejected():
    b = ZeroRateBias(BiasParams(settle_s=0.0, min_duration_s=0.5, max_bias_dps=1.0), initial_dps=0.02)
    feed(b, [(5.0, True)] * 200)  # "standing" but turning at 5 deg/s: turned by hand
    feed(b, [(0.0, False)], t0=2.0)
    assert b.bias_dps == 0.02 and b.rejected == 1 and b.updates == 0


def test_heading_drift_over_a_minute_with_and_without():
    """0.1 deg/s bias: 6 deg of heading over 60 s uncorrected; after a 2 s stop, < 0.05 deg."""
    bias = 0.1
    b = ZeroRateBias()
    feed(b, [(bias, True)] * 200)
    raw_heading = corrected_heading = 0.0
    out = feed(b, [(bias, False)] * 6000, t0=2.0)  # 60 s driving straight
    for s in out:
        raw_heading += bias / HZ
        corrected_heading += s.yaw_rate_dps / HZ
    assert raw_heading == pytest.approx(6.0)
    assert abs(corrected_heading) < 0.05


def test_bad_params():
    with pytest.raises(ValueError, match="settle_s"):
        BiasParams(settle_s=-1)
    with pytest.raises(ValueError, match="max_bias_dps"):
        BiasParams(max_bias_dps=0)
