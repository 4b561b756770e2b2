"""GPS + odometry EKF on a simulated drive (seeded)."""

import math

import numpy as np
import pytest

from wheatnav.gps.fusion import FusionParams, PositionFilter, track_deg_to_heading_rad

L = 1.0


def _drive(seconds=120.0, dt=0.1, seed=0):
    """True bicycle-model trajectory: (t, x, y, heading, v, steer_deg) rows."""
    rows = []
    x = y = th = 0.0
    for k in range(int(seconds / dt)):
        t = k * dt
        v = 1.0
        steer = 15.0 * math.sin(2 * math.pi * t / 40.0)
        rows.append((t, x, y, th, v, steer))
        x += v * math.cos(th) * dt
        y += v * math.sin(th) * dt
        th += v * math.tan(math.radians(steer)) / L * dt
    return np.asarray(rows)


def _run(outage=None, outlier_at=None, gps_sigma=0.5, seed=1):
    rng = np.random.default_rng(seed)
    truth = _drive()
    f = PositionFilter(FusionParams(wheelbase_m=L))
    errs, after_outage, gated = [], None, []
    for t, x, y, _th, v, steer in truth:
        f.predict(t)
        if abs(t - round(t)) < 1e-6:  # 1 Hz GPS
            in_out = outage is not None and outage[0] <= t < outage[1]
            if outage is not None and after_outage is None and t >= outage[1]:
                e = f.estimate()
                after_outage = math.hypot(e.x_m - x, e.y_m - y)
            if not in_out:
                zx, zy = x + rng.normal(0, gps_sigma), y + rng.normal(0, gps_sigma)
                if outlier_at is not None and abs(t - outlier_at) < 1e-6:
                    zx += 25.0
                ok = f.update_gps(t, zx, zy, gps_sigma)
                if not ok:
                    gated.append(t)
        # Odometry: 3 % scale error and steering noise.
        f.set_odometry(v * 1.03, steer + rng.normal(0, 1.0))
        e = f.estimate()
        if e is not None and t > 20:
            errs.append(math.hypot(e.x_m - x, e.y_m - y))
    return np.asarray(errs), after_outage, gated, f


def test_fused_error_below_gps_noise():
    errs, _, _, f = _run()
    rms = float(np.sqrt(np.mean(errs**2)))
    raw_rms = 0.5 * math.sqrt(2)
    assert rms < 0.6 * raw_rms, rms
    assert f.estimate().heading_rad is not None
    assert f.estimate().speed_scale == pytest.approx(1 / 1.03, abs=0.03)


def test_prediction_through_a_15_s_outage():
    _, after, _, _ = _run(outage=(60.0, 75.0))
    assert after is not None and after < 1.5, after


def test_outlier_gated():
    errs, _, gated, f = _run(outlier_at=80.0)
    assert gated == [80.0]
    assert f.rejected == 1
    assert float(np.max(errs)) < 1.5


def test_persistent_offset_reinitialises_on_gps():
    f = PositionFilter(FusionParams(wheelbase_m=L, max_consecutive_rejects=3))
    f.set_odometry(1.0, 0.0)
    for t in range(10):
        f.update_gps(float(t), float(t), 0.0, 0.3)
    assert f.estimate().heading_rad == pytest.approx(0.0, abs=0.1)
    results = [f.update_gps(float(t), float(t) + 50.0, 0.0, 0.3) for t in range(10, 14)]
    assert results[:2] == [False, False]
    assert abs(f.estimate().x_m - 63.0) < 1.0


def test_bad_inputs_raise_value_error():
    f = PositionFilter()
    with pytest.raises(ValueError, match="odometry"):
        f.set_odometry(float("nan"), 0.0)
    f.update_gps(5.0, 0.0, 0.0, 1.0)
    with pytest.raises(ValueError, match="goes back"):
        f.predict(4.0)
    with pytest.raises(ValueError):
        FusionParams(wheelbase_m=0.0)


def test_track_to_heading():
    assert track_deg_to_heading_rad(0.0) == pytest.approx(math.pi / 2)
    assert track_deg_to_heading_rad(90.0) == pytest.approx(0.0)
    assert abs(track_deg_to_heading_rad(270.0)) == pytest.approx(math.pi)


def test_update_fix_with_geodetic_fix_and_nofix():
    from wheatnav.field.enu import Origin, enu_to_geodetic
    from wheatnav.gps.fix import Fix, NoFix, NoFixReason

    o = Origin(33.1, 115.1)
    f = PositionFilter()
    lat, lon, _ = enu_to_geodetic(10.0, -4.0, 0.0, o)
    assert f.update_fix(0.0, Fix(time=None, lat_deg=float(lat), lon_deg=float(lon), hdop=0.8, quality=4), o)
    e = f.estimate()
    assert (e.x_m, e.y_m) == pytest.approx((10.0, -4.0), abs=1e-6)
    assert f.update_fix(1.0, NoFix(NoFixReason.QUALITY_ZERO), o) is False
    assert f.estimate().since_fix_s == pytest.approx(1.0)
