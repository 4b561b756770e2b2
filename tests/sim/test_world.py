import numpy as np
import pytest
import shapely
from shapely.geometry import Polygon, box

from wheatnav.sim.world import CROP, World


@pytest.fixture()
def world(small_scenario):
    return World.from_scenario(small_scenario)


def test_geometry_and_initial_area(world):
    assert world.field_polygon.bounds == (0.0, 0.0, 8.0, 6.0)
    c = world.cell_m
    # ripe crop covers the field except a ragged edge of at most 6 cm
    assert 0.9 * 48.0 < world.crop_area_m2 <= 48.0
    assert world.standing_area_m2() == pytest.approx(world.crop_area_m2)
    st, cnt, geo = world.coverage_grid()
    assert st.sum() * c * c == pytest.approx(world.crop_area_m2)
    assert cnt.max() == 0 and geo.cell_m == c
    r, k = geo.world_to_grid(4.001, 3.001)
    x, y = geo.grid_to_world(r, k)
    assert abs(x - 4.001) <= c / 2 and abs(y - 3.001) <= c / 2
    assert world.cls[r, k] == CROP and st[r, k]


def test_cut_exact_area_cell_aligned_rectangle_and_recut(world):
    a0 = world.standing_area_m2()
    res = world.cut(np.array([[2.0, 1.0], [3.0, 1.0], [3.0, 1.5], [2.0, 1.5]]))
    assert res.area_cut_m2 == pytest.approx(0.5, abs=1e-9)
    assert res.area_recut_m2 == 0.0
    assert world.standing_area_m2() == pytest.approx(a0 - 0.5, abs=1e-9)
    # overlapping second pass: 0.5 x 0.5 m already cut, 0.5 x 0.5 m new
    res2 = world.cut(box(2.5, 1.0, 3.5, 1.5))
    assert res2.area_cut_m2 == pytest.approx(0.25, abs=1e-9)
    assert res2.area_recut_m2 == pytest.approx(0.25, abs=1e-9)
    _, cnt, geo = world.coverage_grid()
    r, k = geo.world_to_grid(2.75, 1.25)
    assert cnt[r, k] == 2
    r, k = geo.world_to_grid(2.25, 1.25)
    assert cnt[r, k] == 1
    # cut cells now hold stubble/straw/soil, never standing crop, and are at most stubble/heap high
    st, _, _ = world.coverage_grid()
    assert not st[geo.world_to_grid(2.6, 1.2)]


def test_cut_triangle_matches_cell_centre_count(world):
    tri = Polygon([(1.03, 1.01), (5.27, 1.44), (2.61, 4.9)])
    st0, _, geo = world.coverage_grid()
    rows, cols = np.nonzero(st0)
    x, y = geo.grid_to_world(rows, cols)
    expected = shapely.contains_xy(tri, x, y).sum() * geo.cell_m**2
    res = world.cut(tri)
    assert res.area_cut_m2 == pytest.approx(expected, abs=1e-9)
    assert abs(res.area_cut_m2 - tri.area) < 0.02 * tri.area


def test_cut_outside_field_and_bad_polygon(world):
    assert world.cut(box(-1.5, -1.5, -0.5, -0.5)) == (0.0, 0.0)
    assert world.cut(box(100, 100, 101, 101)) == (0.0, 0.0)
    with pytest.raises(ValueError, match="polygon"):
        world.cut(np.zeros((2, 2)))
    with pytest.raises(ValueError, match="polygon"):
        world.cut([[0, 0], [1, np.nan], [1, 1]])


def test_deterministic_and_seed_varies_appearance(small_scenario):
    a = World.from_scenario(small_scenario)
    b = World.from_scenario(small_scenario)
    assert np.array_equal(a.height, b.height) and np.array_equal(a.colour, b.colour)
    c = World.from_scenario(small_scenario.with_overrides({"seed": 2}))
    assert a.appearance.soil_bgr != c.appearance.soil_bgr
    assert not np.array_equal(a.height, c.height)


def test_heights_and_neighbours(small_scenario, world):
    crop = world.cls == CROP
    h = world.height[crop]
    assert 0.7 < np.percentile(h, 1) and np.percentile(h, 99) < 1.2
    # stubble after a cut is 5-15 cm high (straw heaps may be higher, straw flat)
    world.cut(box(0, 0, 8, 6))
    from wheatnav.sim.world import STUBBLE

    stub = world.height[world.cls == STUBBLE]
    assert stub.size > 0 and 0.05 <= stub.min() and stub.max() <= 0.15 + 1e-6
    none = World.from_scenario(small_scenario.with_overrides({"field.neighbour_north": "none"}))
    r, k = none.geometry.world_to_grid(4.0, 6.0 + 2.0 + 1.0)
    assert none.height[r, k] < 0.5
    r, k = world.geometry.world_to_grid(4.0, 6.0 + 2.0 + 1.0)
    assert world.height[r, k] > 0.5
