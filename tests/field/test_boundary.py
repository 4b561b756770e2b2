"""Rectangle fits, GeoJSON round trip, corrupt and self-intersecting boundaries."""

import json
import math

import numpy as np
import pytest
from shapely.geometry import Polygon

from wheatnav.field.boundary import (
    Boundary,
    BoundaryError,
    Rectangle,
    fit_rectangle,
    load_boundary,
    min_area_rectangle,
)
from wheatnav.field.enu import Origin


def _rect(angle_deg=30.0, length=40.0, width=25.0, center=(10.0, -5.0)):
    return Rectangle(center, length, width, math.radians(angle_deg))


def test_fit_exact_corners():
    r = _rect()
    f = fit_rectangle(r.corners())
    assert f.length_m == pytest.approx(40.0, abs=1e-9) and f.width_m == pytest.approx(25.0, abs=1e-9)
    assert math.degrees(f.angle_rad) == pytest.approx(30.0, abs=1e-9)
    assert f.center_xy == pytest.approx((10.0, -5.0), abs=1e-9)


def test_fit_noisy_corners_within_noise():
    rng = np.random.default_rng(3)
    c = _rect(angle_deg=100.0).corners() + rng.normal(0, 0.3, (4, 2))
    f = fit_rectangle(c)
    assert abs(f.length_m - 40) < 1.0 and abs(f.width_m - 25) < 1.0  # 3 sigma of 0.3 m corner noise
    assert abs(math.degrees(f.angle_rad) - 100.0) < 1.5


def test_fit_edge_points_least_squares():
    rng = np.random.default_rng(4)
    corners = _rect(angle_deg=12.0).corners()
    pts = []
    for a, b in zip(corners, np.roll(corners, -1, axis=0), strict=True):
        for s in np.linspace(0, 1, 25, endpoint=False):
            pts.append(a + s * (b - a))
    pts = np.asarray(pts) + rng.normal(0, 0.2, (len(pts), 2))
    f = fit_rectangle(pts)
    assert abs(f.length_m - 40) < 0.3 and abs(f.width_m - 25) < 0.3
    assert abs(math.degrees(f.angle_rad) - 12.0) < 0.5
    assert f.rms_m == pytest.approx(0.2, abs=0.08)
    m = min_area_rectangle(pts)
    assert m.length_m >= f.length_m - 0.5  # the enclosing one is bigger than the LS one


def test_geojson_round_trip_is_atomic_and_exact(tmp_path):
    o = Origin(33.1, 115.1, 20.0)
    r = _rect()
    b = Boundary(o, Polygon(r.corners()), r, {"recorded_with": "corners"})
    path = b.save(tmp_path / "f.geojson")
    assert not list(tmp_path.glob(".*tmp"))
    back = load_boundary(path)
    assert back.area_m2 == pytest.approx(1000.0, abs=0.01)  # 1e-9 deg rounding in the file
    assert back.rectangle.length_m == pytest.approx(40.0)
    assert back.origin == o
    assert back.properties["recorded_with"] == "corners"
    ring = json.loads(path.read_text())["geometry"]["coordinates"][0]
    assert ring[0] == ring[-1] and 114 < ring[0][0] < 116  # [lon, lat] order


@pytest.mark.parametrize("text, words", [
    ("{not json", "not valid JSON (line 1"),
    ('{"type": "Point", "coordinates": [1, 2]}', "not a Feature"),
    ('{"type": "Feature", "geometry": {"type": "Polygon", "coordinates": [[[1, 2], [3]]]}}', "not a GeoJSON polygon"),
    ('{"type": "Polygon", "coordinates": [[[200, 2], [201, 2], [201, 3], [200, 2]]]}', "not [lon, lat]"),
    ('[1, 2, 3]', "top level"),
    ('{"type": "FeatureCollection", "features": []}', "0 polygons"),
])
def test_corrupt_geojson_one_line_errors(tmp_path, text, words):
    p = tmp_path / "bad.geojson"
    p.write_text(text)
    with pytest.raises(BoundaryError) as info:
        load_boundary(p)
    msg = str(info.value)
    assert words in msg and str(p) in msg and "\n" not in msg


def test_self_intersecting_boundary_rejected(tmp_path):
    bow = {"type": "Polygon", "coordinates": [[[115.1, 33.1], [115.101, 33.101], [115.101, 33.1],
                                                [115.1, 33.101], [115.1, 33.1]]]}
    p = tmp_path / "bow.geojson"
    p.write_text(json.dumps(bow))
    with pytest.raises(BoundaryError, match="crosses itself"):
        load_boundary(p)
    with pytest.raises(BoundaryError):
        load_boundary(tmp_path / "missing.geojson")


def test_fit_corners_marked_out_of_order():
    c = _rect(angle_deg=20.0).corners()[[0, 2, 1, 3]]  # a bow-tie order
    f = fit_rectangle(c)
    assert (f.length_m, f.width_m) == pytest.approx((40.0, 25.0), abs=1e-9)
