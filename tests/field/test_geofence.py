"""Geofence: inside/outside, signed distance, margin, no-fix handling."""

import numpy as np
import pytest
from shapely.geometry import Polygon

from wheatnav.field.boundary import Boundary, BoundaryError
from wheatnav.field.enu import Origin, enu_to_geodetic
from wheatnav.field.geofence import FenceState, Geofence
from wheatnav.gps.fix import Fix, NoFix, NoFixReason

SQUARE = Polygon([(0, 0), (20, 0), (20, 10), (0, 10)])


def test_signed_distance_exact():
    g = Geofence(SQUARE, margin_m=1.0)
    d = g.signed_distance(np.array([10.0, 0.5, -3.0, 23.0, 10.0]), np.array([5.0, 5.0, 5.0, 14.0, 10.0]))
    assert d == pytest.approx([5.0, 0.5, -3.0, -5.0, 0.0])


def test_states_with_margin():
    g = Geofence(SQUARE, margin_m=1.0)
    assert g.check(10, 5).state is FenceState.INSIDE
    assert g.check(10, 9.5).state is FenceState.NEAR_EDGE
    assert g.check(10, 11).state is FenceState.OUTSIDE
    assert g.check(None, None).state is FenceState.UNKNOWN


def test_check_fix_and_no_fix():
    o = Origin(33.1, 115.1)
    g = Geofence(Boundary(o, SQUARE), margin_m=2.0)
    lat, lon, _ = enu_to_geodetic(5.0, 5.0, 0.0, o)
    rep = g.check_fix(Fix(time=None, lat_deg=lat, lon_deg=lon))
    assert rep.state is FenceState.INSIDE and rep.distance_m == pytest.approx(5.0, abs=1e-3)
    assert g.check_fix(NoFix(NoFixReason.QUALITY_ZERO)).state is FenceState.UNKNOWN


def test_bad_fences():
    with pytest.raises(BoundaryError, match="crosses itself"):
        Geofence(Polygon([(0, 0), (10, 10), (10, 0), (0, 10)]))
    with pytest.raises(ValueError, match="margin"):
        Geofence(SQUARE, margin_m=-1)
