"""Geodetic <-> ENU about a field origin."""

import numpy as np
import pytest

from wheatnav.field.enu import Origin, enu_to_geodetic, geodetic_to_enu


def test_round_trip_sub_millimetre():
    o = Origin(33.102072, 115.114294, 30.0)
    rng = np.random.default_rng(0)
    e = rng.uniform(-2000, 2000, 200)
    n = rng.uniform(-2000, 2000, 200)
    u = rng.uniform(-20, 20, 200)
    lat, lon, alt = enu_to_geodetic(e, n, u, o)
    e2, n2, u2 = geodetic_to_enu(lat, lon, alt, o)
    assert np.max(np.abs(e2 - e)) < 1e-6 and np.max(np.abs(n2 - n)) < 1e-6 and np.max(np.abs(u2 - u)) < 1e-6


def test_known_distances():
    o = Origin(0.0, 0.0, 0.0)
    e, n, _ = geodetic_to_enu(0.0, 0.001, 0.0, o)  # 0.001 deg of longitude at the equator
    assert e == pytest.approx(111.319, abs=0.01) and abs(n) < 1e-3
    e, n, _ = geodetic_to_enu(0.001, 0.0, 0.0, o)
    assert n == pytest.approx(110.574, abs=0.01)


def test_origin_and_input_validation():
    with pytest.raises(ValueError, match="not a WGS84"):
        Origin(95.0, 0.0)
    with pytest.raises(ValueError):
        geodetic_to_enu(91.0, 0.0, 0.0, Origin(0.0, 0.0))
