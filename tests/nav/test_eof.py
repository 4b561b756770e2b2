"""End-of-field detector on synthetic observation sequences."""

import numpy as np
import pytest

from wheatnav.nav.config import EofConfig
from wheatnav.nav.eof import EndOfFieldDetector

TWO = EofConfig(confirm_frames=2)


def run(dist, height=None, step_m=0.1, cfg=TWO):
    det = EndOfFieldDetector(cfg)
    for k, d in enumerate(dist):
        h = None if height is None else height[k]
        ev = det.update(d, h, travelled_m=k * step_m)
        if ev is not None:
            return k, ev
    return None, None


def test_noisy_continuous_field_never_fires():
    rng = np.random.default_rng(0)
    d = 0.89 + rng.normal(0, 0.05, 500)
    h = 300 + rng.normal(0, 15, 500)
    assert run(d, h) == (None, None)


def test_jump_to_the_neighbouring_field_fires_after_confirmation():
    rng = np.random.default_rng(1)
    d = np.r_[0.89 + rng.normal(0, 0.03, 150), 3.1 + rng.normal(0, 0.1, 20)]
    k, ev = run(d)
    assert k == 151  # second consecutive frame
    assert ev.reason == "distance_jump"
    assert ev.travelled_m == pytest.approx(15.1)
    assert ev.baseline_distance_m == pytest.approx(0.89, abs=0.03)


def test_single_spike_does_not_fire_nor_spoil_the_baseline():
    d = np.full(200, 0.89)
    d[[60, 90, 120]] = 3.0
    assert run(d) == (None, None)


def test_no_neighbouring_field_fires_on_no_crop_ahead():
    d = [0.89] * 50 + [None] * 5
    k, ev = run(d)
    assert k == 51 and ev.reason == "no_crop_ahead"


def test_height_drop_alone_fires():
    d = [0.89] * 60
    h = [300.0] * 40 + [120.0] * 20
    k, ev = run(d, h)
    assert k == 41 and ev.reason == "height_drop"


def test_no_fire_while_settling_after_a_turn():
    d = [None] * 10 + [0.89] * 30
    cfg = EofConfig(min_run_m=1.5, confirm_frames=2)
    assert run(d, step_m=0.1, cfg=cfg) == (None, None)


def test_three_confirm_frames_ignore_a_two_frame_hole():
    d = [0.89] * 60 + [3.0, 3.0] + [0.89] * 20 + [3.0] * 5
    k, ev = run(d, cfg=EofConfig(confirm_frames=3))
    assert k == 84 and ev.reason == "distance_jump"


def test_baseline_seeded_from_geometry_ignores_a_slow_creep():
    det = EndOfFieldDetector(EofConfig(confirm_frames=2), expected_distance_m=0.9)
    fired = None
    # A thinning block ahead: the distance creeps up 0.3 m, then the real jump to 2.5 m.
    for k, d in enumerate(list(np.linspace(0.9, 1.2, 30)) + [2.5] * 3):
        fired = fired or det.update(float(d), None, 2.0 + 0.1 * k)
    assert fired is not None and fired.travelled_m == pytest.approx(2.0 + 0.1 * 31)


def test_fires_once_per_run_and_rearms():
    det = EndOfFieldDetector(EofConfig(confirm_frames=1))
    for k in range(30):
        det.update(0.89, None, 2 + k * 0.1)
    assert det.update(3.0, None, 5.0) is not None
    assert det.update(3.0, None, 5.1) is None
    det.rearm()
    assert det.update(3.0, None, 5.2) is not None  # baseline kept
