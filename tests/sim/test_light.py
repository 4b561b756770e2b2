from datetime import datetime

import numpy as np
import pytest

from wheatnav.sim import light as L
from wheatnav.sim.scenario import load_scenario


def test_islamabad_late_april_noon_and_morning():
    # 25 April: declination ~ +13.3 deg -> noon elevation ~ 90 - 33.68 + 13.3 = 69.6 deg,
    # solar noon ~ 12:06 PKT (longitude 73.05 E vs the 75 E zone meridian, equation of time +2 min)
    el, az = L.sun_position(datetime(2026, 4, 25, 7, 6), 33.68, 73.05)
    assert el == pytest.approx(69.6, abs=0.5)
    assert az == pytest.approx(180.0, abs=3.0)
    el9, az9 = L.sun_position(datetime(2026, 4, 25, 4, 0), 33.68, 73.05)  # 09:00 PKT
    assert 35 < el9 < 45 and 85 < az9 < 110
    el16, az16 = L.sun_position(datetime(2026, 4, 25, 11, 0), 33.68, 73.05)  # 16:00 PKT
    assert 30 < el16 < 45 and 250 < az16 < 280


def test_sun_state_morning_warmer_and_darker_than_noon():
    m = L.sun_state(load_scenario(overrides={"sun.time": "09:00"}))
    n = L.sun_state(load_scenario(overrides={"sun.time": "12:00"}))
    assert m.colour_temp_k < n.colour_temp_k
    assert m.direct < n.direct
    assert m.direction[0] > 0.3  # morning sun in the east (+x)


def test_tone_map_pure_and_clips():
    x = np.full((4, 4, 3), 0.2, np.float32)
    y = L.tone_map(x, 1.0, 0.5)
    assert np.all(x == 0.2)
    assert np.all((y > 0) & (y <= 1))
    assert L.tone_map(x, 100.0, 1.0).max() == pytest.approx(1.0)


def test_jpeg_round_trip_and_blur():
    img = (np.random.default_rng(0).random((32, 48, 3)) * 255).astype(np.uint8)
    out = L.jpeg_round_trip(img, 80)
    assert out.shape == img.shape and 1 < np.abs(out.astype(int) - img).mean() < 60
    assert L.jpeg_round_trip(img, 0) is img
    bl = L.motion_blur(img, 9)
    assert bl.std() < img.std()
