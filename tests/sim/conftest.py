import pytest

from wheatnav.sim.scenario import load_scenario

SMALL = {
    "field.length_m": 8.0, "field.width_m": 6.0, "field.neighbour_depth_m": 2.0,
    "weeds.patches": 0, "crop.unripe_patch": False, "stubble.heaps": 2,
}


@pytest.fixture(scope="session")
def small_scenario():
    return load_scenario(overrides=SMALL)
