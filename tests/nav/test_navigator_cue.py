"""The end-of-field cue is judged in the corridor the bar will cut, not straight ahead of the camera."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from navhelpers import Bench, Obs

from wheatnav.nav.navigator import NavState

W, H = 640, 480  # the Bench camera's frame size


@dataclass(frozen=True)
class ColObs(Obs):
    """Observation with the mask's per-column extents (what `bar_front_signal` reads)."""

    bottom_rows: np.ndarray | None = None
    top_rows: np.ndarray | None = None


def _cols(crop: bool) -> dict:
    """Every column holds crop down to the image bottom (the stand in front of the bar), or none."""
    return {"bottom_rows": np.full(W, H - 1 if crop else -1, np.int32),
            "top_rows": np.full(W, 0 if crop else -1, np.int32)}


IN_CROP = ColObs(**_cols(True))
# False crop straight ahead (the harvester's shadow on the stubble beside the edge) has gone:
# vision's straight-ahead front jumps, the bar's corridor still holds the stand.
AHEAD_JUMPS = ColObs(crop_distance_m=3.2, apparent_height_px=90.0, **_cols(True))
# The real end: the corridor is empty too.
FIELD_END = ColObs(crop_distance_m=3.2, apparent_height_px=90.0, **_cols(False))


def _near_the_end(**overrides) -> Bench:
    b = Bench(**overrides).to_follow()
    # inside the plan's window (0.5 m before the planned end), where a cue is accepted
    b.drive_to_end(IN_CROP, extra_m=-0.3)
    assert b.nav.state is NavState.FOLLOW
    return b


def test_a_straight_ahead_jump_with_crop_in_the_bar_corridor_does_not_end_the_run():
    b = _near_the_end()
    n = 0
    while b.nav.travelled_m < b.nav.expected_run_m() - 0.03:  # ~0.27 m: many more than 3 frames
        b.step(AHEAD_JUMPS)
        n += 1
    assert n >= 8
    assert b.nav.state is NavState.FOLLOW
    assert b.nav.log.eof_events == []
    assert len(b.nav.log.deferred_eof) >= n - 3  # withheld on every frame from the 3rd on


def test_past_the_expected_end_line_the_straight_ahead_cue_ends_the_run_alone():
    # false crop can also hold the corridor's front at the image bottom after the real end
    b = _near_the_end()
    assert b.until(NavState.END_OF_FIELD, AHEAD_JUMPS, max_steps=40)
    ev = b.nav.log.eof_events[-1]
    assert ev["source"] == "vision"
    assert ev["expected_m"] <= ev["travelled_m"] < ev["expected_m"] + 0.05


def test_without_the_corridor_check_the_same_frames_end_the_run():
    # the behaviour this guards against (eof.ahead_needs_bar off: the straight-ahead cue alone)
    b = _near_the_end(**{"eof.ahead_needs_bar": False})
    assert b.until(NavState.END_OF_FIELD, AHEAD_JUMPS, max_steps=20)


def test_the_real_end_fires_on_the_corridor():
    b = _near_the_end()
    assert b.until(NavState.END_OF_FIELD, FIELD_END, max_steps=4)  # 3 confirming frames
    assert b.nav.log.eof_events[-1]["source"] == "vision"


def test_a_straight_ahead_cue_already_confirmed_fires_as_soon_as_the_corridor_agrees():
    b = _near_the_end()
    for _ in range(5):
        b.step(AHEAD_JUMPS)
    assert b.nav.state is NavState.FOLLOW
    travelled = b.nav.travelled_m
    b.step(FIELD_END)  # first frame the corridor shows it: the straight-ahead confirmation counts
    assert b.nav.state is NavState.END_OF_FIELD
    assert b.nav.log.eof_events[-1]["travelled_m"] < travelled + 0.05


def test_before_the_window_a_straight_ahead_cue_is_rejected_as_any_early_cue():
    b = Bench(12.0, 8.0).to_follow()
    while b.nav.travelled_m < 4.0:
        b.step(IN_CROP)
    for _ in range(10):
        b.step(AHEAD_JUMPS)
    assert b.nav.state is NavState.FOLLOW
    assert len(b.nav.log.rejected_eof) >= 1 and b.nav.log.deferred_eof == []
