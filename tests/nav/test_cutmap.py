"""The navigator's cut map: swept area, end line and edge, against exact hand geometry."""

from __future__ import annotations

import math

import numpy as np
import pytest

from wheatnav.camera.model import Pose2D
from wheatnav.nav.cutmap import CutMap


def _sweep_straight(m: CutMap, x_from: float, x_to: float, y_left: float, y_right: float, step=0.03):
    """Bar across y in [y_right, y_left] driven along x from x_from to x_to."""
    n = int(abs(x_to - x_from) / step) + 1
    for x in np.linspace(x_from, x_to, n):
        m.sweep(np.array([[x, y_left], [x, y_right]]))
    m.sweep(None)


def test_swept_area_is_the_bar_times_the_distance():
    m = CutMap((0.0, 0.0, 10.0, 6.0), cell_m=0.025)
    _sweep_straight(m, 8.0, 2.0, 1.2, 0.0)
    area = float(m.cut.sum()) * m.cell_m ** 2
    assert area == pytest.approx(6.0 * 1.2, rel=0.02)
    # nothing outside the swept rectangle (one cell of rasterisation slack)
    assert not m.cut[:, : int((2.0 - 0.05 - m.ox) / m.cell_m)].any()
    assert not m.uncut(np.array([5.0]), np.array([0.6]))[0]
    assert m.uncut(np.array([5.0]), np.array([1.3]))[0]


def test_cutter_off_leaves_no_trail():
    m = CutMap((0.0, 0.0, 10.0, 6.0))
    m.sweep(np.array([[8.0, 1.2], [8.0, 0.0]]))
    m.sweep(None)  # cutter off while moving
    m.sweep(np.array([[3.0, 1.2], [3.0, 0.0]]))
    assert m.cut.sum() == 0


def test_outside_the_field_is_never_uncut():
    m = CutMap((0.0, 0.0, 10.0, 6.0))
    inside = m.uncut(np.array([0.1, 9.9, 5.0]), np.array([0.1, 5.9, 3.0]))
    outside = m.uncut(np.array([-0.1, 10.1, 5.0, 5.0]), np.array([3.0, 3.0, -0.1, 6.1]))
    assert inside.all() and not outside.any()


def test_end_ahead_is_the_inner_edge_of_an_earlier_strip():
    m = CutMap((0.0, 0.0, 10.0, 6.0))
    # west strip, cut heading north: x in [0, 1.1]
    n = 200
    for y in np.linspace(0.0, 6.0, n):
        m.sweep(np.array([[-0.1, y], [1.1, y]]))
    m.sweep(None)
    # bar centre at x = 8 heading west, in the crop: the crop ends at x = 1.1
    d = m.end_ahead((8.0, 2.0), math.pi, 0.36)
    assert d == pytest.approx(8.0 - 1.1, abs=0.04)
    # heading east the crop ends at the field boundary
    assert m.end_ahead((8.0, 2.0), 0.0, 0.36) == pytest.approx(2.0, abs=0.04)
    # nothing ahead: beyond the field
    assert m.end_ahead((11.0, 2.0), 0.0, 0.36) is None


def test_edge_lateral_finds_the_cut_line_left_of_the_vehicle():
    m = CutMap((0.0, 0.0, 10.0, 6.0))
    _sweep_straight(m, 9.5, 0.5, 1.1, -0.1)  # south strip, y < 1.1 cut
    # heading west (pi) at y = 1.6: left is south; the edge y = 1.1 lies 0.5 m to the left
    pose = Pose2D(6.0, 1.6, math.pi)
    lat = m.edge_lateral(pose, np.array([0.5, 1.0, 2.0]), 1.5, -1.0)
    np.testing.assert_allclose(lat, 0.5, atol=0.035)
    # a scan that starts in the crop reports the first sample (the caller discards it)
    lat2 = m.edge_lateral(pose, np.array([1.0]), 0.3, -1.0)
    assert lat2[0] == pytest.approx(0.3, abs=1e-9)
    # no crop on the scan: NaN
    lat3 = m.edge_lateral(Pose2D(6.0, 0.5, math.pi), np.array([1.0]), 0.4, -0.4)
    assert np.isnan(lat3[0])


@pytest.mark.parametrize("bad", [dict(field_xy=(0, 0, 0, 5)), dict(field_xy=(0, 0, 5, 5), cell_m=0.0),
                                 dict(field_xy=(0, 0, 5, 5), cell_m=2.0)])
def test_bad_arguments_raise(bad):
    with pytest.raises(ValueError):
        CutMap(**bad)


def test_end_ahead_ignores_a_sliver_beyond_an_earlier_strip():
    m = CutMap((0.0, 0.0, 10.0, 6.0))
    for y in np.linspace(0.0, 6.0, 200):  # west strip x in [0.1, 1.2]; a 0.1 m sliver x < 0.1 stands
        m.sweep(np.array([[0.1, y], [1.2, y]]))
    m.sweep(None)
    assert m.uncut(np.array([0.05]), np.array([3.0]))[0]
    assert m.end_ahead((8.0, 2.0), math.pi, 0.36) == pytest.approx(8.0 - 1.2, abs=0.04)
    # a ragged end (gaps shorter than max_gap_m) is bridged
    m2 = CutMap((0.0, 0.0, 10.0, 6.0))
    for x0 in (3.0, 3.6):
        _sweep_straight(m2, x0 + 0.3, x0, 3.0, 1.0, step=0.01)
    assert m2.end_ahead((8.0, 2.0), math.pi, 0.36) == pytest.approx(8.0, abs=0.04)
    assert m2.end_ahead((8.0, 2.0), math.pi, 0.36, max_gap_m=0.2) == pytest.approx(8.0 - 3.9, abs=0.04)
