"""The end-of-field cue is judged in the corridor the bar will cut, not straight ahead of the camera."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pytest
from navhelpers import Bench, Obs, follow_to_line, step_to_end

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


# ---------------------------------------------------------------- the cue measures the end line (eof.predict_line)
# session 5's end-of-field rules under slip, off in the packaged config (measured mixed), on here
EOF_S5 = {"eof.patch_to_expected": True, "eof.consistent_window_m": 1.0, "eof.leftover_margin_m": 1.0,
          "eof.map_end_near_plan": True}
FPS_EVERY = 4  # a frame every 4th 20 Hz step: 5 frames/s, 0.12 m between frames at 0.6 m/s


def _front_at(b: Bench, ahead_of_bar_m: float) -> ColObs:
    """The corridor's nearest crop ``ahead_of_bar_m`` in front of the bar (every column)."""
    cam = b.nav.camera
    row, _ = cam.ground_to_pixel(np.array([b.vp.cutter_forward_m + ahead_of_bar_m]), np.array([-0.5]))
    r = int(round(float(row[0])))
    assert 0 <= r < H - 5
    return ColObs(crop_distance_m=3.2, apparent_height_px=90.0,
                  bottom_rows=np.full(W, r, np.int32), top_rows=np.full(W, max(0, r - 60), np.int32))


def _to_line(b: Bench, line_m: float) -> None:
    """Follow in the stand until the bar is at ``line_m`` (distance driven) on a frame step."""
    follow_to_line(b, line_m, IN_CROP, FPS_EVERY)


def _end_after(b: Bench, frame_for, max_steps=200) -> dict:
    return step_to_end(b, frame_for, FPS_EVERY, max_steps)


def test_no_neighbouring_field_the_run_ends_at_the_cue_onset_not_after_confirmation():
    # the field ends at the planned line; nothing beyond it ("no crop ahead" in the corridor)
    ends = {}
    for predict in (True, False):
        b = Bench(**{"eof.predict_line": predict}).to_follow()
        line = b.nav.expected_run_m()
        _to_line(b, line)
        ev = _end_after(b, lambda _: FIELD_END)
        ends[predict] = ev["travelled_m"] - line
        if predict:
            assert ev["predicted"] and ev["source"] == "vision"
            assert ev["line_m"] == pytest.approx(line, abs=0.07)  # between the last stand frame and the cue
    # eof.predict_frames = 2 frames (0.12 m apart) instead of confirm_frames = 3
    assert ends[True] < 0.25 and ends[False] > ends[True] + 0.1


def test_crop_beyond_where_the_plan_puts_the_neighbour_ends_the_run_on_the_first_frame():
    b = Bench().to_follow()
    line = b.nav.expected_run_m()
    beyond = b.nav._beyond_end_m()
    assert beyond == pytest.approx(b.planner.gap_m)  # first run: the field's border, then the gap
    _to_line(b, line)
    at = b.nav.travelled_m
    ev = _end_after(b, lambda bb: _front_at(bb, line - bb.nav.travelled_m + beyond))
    assert ev["predicted"] and ev["reason"] == "distance_jump"
    assert ev["travelled_m"] < at + 0.04  # the first cue frame (one 20 Hz step on)
    assert b.nav._eof_offset_m == pytest.approx(ev["travelled_m"] - ev["line_m"])
    assert b.nav._eof_offset_m < 0.1  # not the confirmation's ~0.27 m


def test_corridor_empty_before_the_end_the_run_goes_on_to_the_line_the_crop_beyond_puts():
    # vision misses the stand's last 0.9 m (a bare patch at the end, crop it does not see): the
    # corridor's front jumps 0.9 m early, to the neighbouring field, which stays put
    ends = {}
    for predict in (True, False):
        b = Bench(12.0, 8.0, **{"eof.predict_line": predict}).to_follow()
        line = b.nav.expected_run_m()
        beyond = b.nav._beyond_end_m()
        _to_line(b, line - 0.9)
        ev = _end_after(b, lambda bb, line=line, beyond=beyond: _front_at(
            bb, (line - bb.nav.travelled_m) / bb.nav.odo_scale + beyond))
        ends[predict] = ev["travelled_m"] - line
    assert abs(ends[True]) < 0.1
    assert ends[False] < -0.2  # the confirmed cue, once inside the plan's window: early


def test_vision_end_flag_ends_the_run_when_false_crop_holds_the_corridor():
    # the vehicle's shadow on the stubble keeps the corridor's front at the bar after the end;
    # vision's own cue (the cut/uncut edge ends right ahead) says the end
    flagged = ColObs(end_of_field=True, **_cols(True))
    ends = {}
    for flag in (True, False):
        b = Bench(**{"eof.vision_flag": flag}).to_follow()
        line = b.nav.expected_run_m()
        _to_line(b, line)
        ev = _end_after(b, lambda _: flagged, max_steps=2000)
        ends[flag] = (ev["travelled_m"] - line, ev["source"], ev["reason"])
    assert ends[True][0] < 0.25 and ends[True][1:] == ("vision", "vision_end")
    assert ends[False][1] == "odometry"  # the plan's overrun, much later
    assert ends[False][0] > 0.5


def test_vision_end_flag_before_the_window_is_ignored():
    flagged = ColObs(end_of_field=True, **_cols(True))
    b = Bench(12.0, 8.0, **{"eof.vision_flag": True}).to_follow()
    while b.nav.travelled_m < 4.0:
        b.step(IN_CROP, frames_every=FPS_EVERY)
    for _ in range(40):
        b.step(flagged, frames_every=FPS_EVERY)
    assert b.nav.state is NavState.FOLLOW and b.nav.log.eof_events == []


def test_crop_beyond_that_moves_with_the_vehicle_does_not_hold_the_run_on():
    # the far end of the vehicle's own shadow: "crop beyond" always 0.8 m farther than the
    # neighbouring field would be; never a fixed end line, so the confirmed cue ends the run
    b = Bench(12.0, 8.0).to_follow()
    line = b.nav.expected_run_m()
    beyond = b.nav._beyond_end_m()
    _to_line(b, line - 0.2)
    ev = _end_after(b, lambda bb: _front_at(bb, beyond + 0.8))
    assert ev["source"] == "vision" and not ev["predicted"]
    assert -0.2 <= ev["travelled_m"] - line < 0.2


def _window_start(b: Bench) -> float:
    expected = b.nav.expected_run_m()
    return b.nav._window_expected_m(expected) - b.nav._end_windows(expected)[0]


def test_a_cue_onset_far_behind_the_bar_is_no_end_line_for_the_turn():
    # the corridor shows no crop from 2 m before the expected end on, nothing beyond (rejected as
    # early, then confirmed in the window): its onset is no end line; the run goes on to the
    # expected line and ends there, which is where the turn starts (eof.held_line_to_window)
    b = Bench(12.0, 8.0).to_follow()
    line = b.nav.expected_run_m()
    _to_line(b, line - 2.0)
    ev = _end_after(b, lambda _: FIELD_END, max_steps=400)
    held = [d for d in b.nav.log.deferred_eof if "patch_to_m" in d]
    assert held and held[0]["patch_to_m"] == pytest.approx(line, abs=1e-3)
    assert not ev["measured"] and ev["line_m"] == pytest.approx(line, abs=1e-3)
    assert 0.0 <= ev["travelled_m"] - line < 0.04
    assert b.nav._eof_offset_m == pytest.approx(ev["travelled_m"] - line, abs=1e-3)


@pytest.mark.parametrize("held", [True, False])
def test_no_crop_beyond_a_cue_held_from_a_patch_before_the_window_moves_nothing(held):
    # No neighbouring field: the corridor loses its crop 0.3 m before the early window opens (a
    # weed / unripe patch at the corner) and nothing stands beyond. The cue is rejected as early
    # and holds; confirmed in the window, its onset 0.4 m behind the bar is no measurement of
    # the end line: the run goes on to the expected line and ends there; the frame is not moved
    # along the run, the map's agreement and the odometry scale learn nothing (before: the run
    # ended at the window's start, the bar taken to be 0.4 m past the line, the frame moved
    # ~0.45 m: sideways for the next run).
    b = Bench(12.0, 8.0, **{"eof.held_line_to_window": held}).to_follow()
    line = b.nav.expected_run_m()
    start = _window_start(b)
    _to_line(b, start - 0.3)
    onset = b.nav.travelled_m
    ev = _end_after(b, lambda _: FIELD_END, max_steps=400)
    assert b.nav.log.rejected_eof  # rejected as early first
    if held:
        assert not ev["measured"]
        assert 0.0 <= ev["travelled_m"] - line < 0.04
        assert b.nav._eof_offset_m < 0.04
        assert b.nav._loc_along == [] and b.nav._odo_ratios == []
    else:
        assert ev["measured"] and ev["line_m"] == pytest.approx(onset, abs=0.13)
        assert start <= ev["travelled_m"] < start + 0.5
        assert b.nav._eof_offset_m == pytest.approx(ev["travelled_m"] - ev["line_m"], abs=1e-6)
        assert b.nav._eof_offset_m > 0.35
        assert b.nav._loc_along and b.nav._loc_along[-1] < -0.8  # the bar read 0.4 m past the line


@pytest.mark.parametrize("plan_window", [True, False])
def test_a_fresh_cue_inside_the_plan_window_but_before_a_narrowed_window_is_a_measurement(plan_window):
    # A trusted cut map narrows the early window to 0.15 m (less than a cue's three-frame
    # confirmation); the frame is 0.3 m off along the run, so the real end comes 0.3 m before
    # the expected line. The cue starts there, is confirmed inside the narrowed window (never
    # rejected as early) and nothing beyond confirms its onset (8 weed patches, lap 2 east:
    # the straight-ahead cue's onset 4 cm from the real end). Its onset is the end line: the
    # run ends on it, measured, and the frame is moved along the run by it. Without
    # eof.held_before_plan_window the onset counted as held: the line was put at the narrowed
    # window's start, nothing learnt, and the next run ran 36.9 cm RMS.
    b = Bench(12.0, 8.0, **{"eof.held_before_plan_window": plan_window}).to_follow()
    wide = b.nav._end_windows
    b.nav._end_windows = lambda expected: (0.15, wide(expected)[1])  # what a trusted map earns
    line = b.nav.expected_run_m()
    win = _window_start(b) + 0.15  # the line the window counts back from (the untrusted map's)
    assert abs(win - line) < 0.05
    _to_line(b, win - 0.3)
    onset = b.nav.travelled_m
    ev = _end_after(b, lambda _: FIELD_END, max_steps=400)
    assert not b.nav.log.rejected_eof  # confirmed inside the window: a fresh cue, not a held one
    if plan_window:
        assert ev["measured"] and ev["line_m"] == pytest.approx(onset, abs=0.13)
        assert ev["travelled_m"] < line  # ended at once, not driven on to the expected line
        assert b.nav._eof_offset_m == pytest.approx(ev["travelled_m"] - ev["line_m"], abs=1e-6)
        assert b.nav._loc_along  # the frame learns from it
    else:
        assert not ev["measured"] and b.nav._loc_along == []


def test_a_cue_before_the_plan_window_still_holds_under_a_narrowed_window():
    # the same narrowed window, the corridor empty from 0.8 m before the expected line (a patch at
    # the corner, nothing beyond): rejected as early, held, on to the expected line, unmeasured
    b = Bench(12.0, 8.0).to_follow()
    wide = b.nav._end_windows
    b.nav._end_windows = lambda expected: (0.15, wide(expected)[1])
    line = b.nav.expected_run_m()
    _to_line(b, line - 0.8)
    ev = _end_after(b, lambda _: FIELD_END, max_steps=400)
    assert b.nav.log.rejected_eof
    assert not ev["measured"] and 0.0 <= ev["travelled_m"] - line < 0.04
    assert b.nav._loc_along == [] and b.nav._odo_ratios == []


@pytest.mark.parametrize("at_expected", [True, False])
def test_a_straight_ahead_cue_held_past_the_expected_line_turns_from_that_line(at_expected):
    # The camera's centre line cues from 0.8 m before the expected line (the bar's corridor still
    # holds the stand, nothing beyond): rejected as early, withheld in the window, it ends the run
    # alone just past the expected line. Its onset is no measurement; the turn starts from the
    # expected line, the bar just past it (eof.held_end_at_expected). The window's start put the
    # bar 0.5 m past the line (north 90, the last lap's 2.25 m west run: 0.65 m, truth 0.04 m;
    # the turn placed 0.38 m short and the next run 10.4 cm RMS).
    b = Bench(12.0, 8.0, **{"eof.held_end_at_expected": at_expected}).to_follow()
    line = b.nav.expected_run_m()
    start = _window_start(b)
    _to_line(b, line - 0.8)
    ev = _end_after(b, lambda _: AHEAD_JUMPS, max_steps=400)
    assert b.nav.log.rejected_eof and ev["source"] == "vision"
    assert not ev["measured"] and line <= ev["travelled_m"] < line + 0.15
    assert b.nav._loc_along == [] and b.nav._odo_ratios == []
    if at_expected:
        assert b.nav._eof_offset_m == pytest.approx(ev["travelled_m"] - line, abs=1e-6)
        assert b.nav._eof_offset_m < 0.15
    else:
        assert b.nav._eof_offset_m == pytest.approx(ev["travelled_m"] - start, abs=0.02)  # (the map moves it 1 cm)
        assert b.nav._eof_offset_m >= 0.5


def _bench_with_a_held_cue(obs):
    # a 12 x 8 m field with a 1 m early window, driven 0.3 m short of it on ``obs`` until a
    # cue holds (from before the window), still following; returns the bench and its expected line
    b = Bench(12.0, 8.0, **{"eof.plan_window_m": 1.0}).to_follow()
    line = b.nav.expected_run_m()
    _to_line(b, _window_start(b) - 0.3)
    while not b.nav._patch_held:
        b.step(obs, frames_every=FPS_EVERY)
        assert b.nav.state is NavState.FOLLOW
    return b, line


@pytest.mark.parametrize("clear_frames,clear_obs", [(1, IN_CROP), (1, AHEAD_JUMPS), (3, IN_CROP)])
def test_a_single_frame_of_crop_does_not_cancel_a_held_cue(clear_frames, clear_obs):
    # the held cue's corridor shows crop on one frame (the thinning end of the stand): the run
    # still goes on to the expected line, and a new onset inside the window -- the corridor's or
    # the straight-ahead cue's (AHEAD_JUMPS: the camera's centre line cues on) -- is no end line
    # then; crop on confirm_frames frames in a row cancels it (then the new cue's measured line
    # counts); a 1 m early window leaves room for both before the expected line
    b, line = _bench_with_a_held_cue(FIELD_END)
    for _ in range(clear_frames * FPS_EVERY):
        b.step(clear_obs, frames_every=FPS_EVERY)
    ev = _end_after(b, lambda _: FIELD_END, max_steps=400)
    if clear_frames == 1:
        assert not ev["measured"] and 0.0 <= ev["travelled_m"] - line < 0.04
    else:
        assert ev["measured"] and ev["travelled_m"] - line < 0.0


def test_a_straight_ahead_cue_confirmed_while_a_cue_holds_does_not_end_the_run():
    # the corridor empties first (its cue holds from before the window), the camera's centre line
    # a few frames later: its cue is confirmed after the corridor's, inside the window, on a
    # frame where the corridor cues again after one frame of crop; its onset is no end line
    # either (before: it ended the field's first run 0.5 m early: no neighbour, seed 1)
    corridor_only = ColObs(**_cols(False))  # the camera's centre line still on the stand
    b, line = _bench_with_a_held_cue(corridor_only)
    assert b.nav.eof_ahead.fired is None
    for obs in (FIELD_END, FIELD_END, AHEAD_JUMPS):  # the corridor clear for a frame, the centre line not
        for _ in range(FPS_EVERY):
            b.step(obs, frames_every=FPS_EVERY)
    assert b.nav.state is NavState.FOLLOW
    ev = _end_after(b, lambda _: FIELD_END, max_steps=400)
    assert not ev["measured"] and 0.0 <= ev["travelled_m"] - line < 0.04


def test_crop_again_after_a_held_cue_cancels_the_run_to_the_expected_line():
    # the corridor's crop comes back behind a patch: the held cue is cancelled and the real end
    # (past the expected line here) ends the run on its own measured line; a 1 m early window
    # leaves room for the confirm_frames frames of crop that cancel it before the expected line
    b = Bench(12.0, 8.0, **{"eof.plan_window_m": 1.0}).to_follow()
    line = b.nav.expected_run_m()
    _to_line(b, _window_start(b) - 0.3)
    while not b.nav._patch_held:
        b.step(FIELD_END, frames_every=FPS_EVERY)
    assert b.nav.state is NavState.FOLLOW and b.nav.travelled_m < line - 0.5
    assert b.nav._patch_line_m == pytest.approx(line)
    _to_line(b, line + 0.3)  # crop again: the patch is behind
    assert b.nav._patch_line_m is None and b.nav.state is NavState.FOLLOW
    ev = _end_after(b, lambda _: FIELD_END)
    assert ev["measured"] and ev["travelled_m"] > line + 0.3


# ---------------------------------------------------------------- a patch before the end (eof.patch_to_expected)
def test_a_patch_before_the_window_with_the_crop_beyond_farther_ends_the_run_at_the_expected_line():
    # the corridor loses its crop 0.9 m before the expected end (unripe plants at a corner): the
    # crop beyond is the neighbouring field, 0.9 m farther than the plan puts it for the cue's
    # onset, its front blurred so that it moves with the vehicle (no steady far line); the
    # confirmed cue comes inside the window but its line lies before it
    # (eof.held_line_to_window off: it would take the "off" case to the expected line too, below)
    ends = {}
    for on in (True, False):
        b = Bench(12.0, 8.0, **{"eof.patch_to_expected": on, "eof.held_line_to_window": False}).to_follow()
        line = b.nav.expected_run_m()
        beyond = b.nav._beyond_end_m()
        _to_line(b, line - 0.9)
        ev = _end_after(b, lambda bb, beyond=beyond: _front_at(bb, beyond + 0.9), max_steps=400)
        ends[on] = (ev["travelled_m"] - line, ev["line_m"] - line)
        if on:
            assert b.nav._eof_offset_m < 0.1  # the turn starts from the expected line
            assert [d for d in b.nav.log.deferred_eof if "patch_to_m" in d]
    assert 0.0 <= ends[True][0] < 0.05 and ends[True][1] == pytest.approx(0.0, abs=1e-6)
    assert ends[False][0] < -0.25 and ends[False][1] < -0.8  # ended at the window's start, on the onset
    # the packaged config: the crop beyond does not confirm the onset, so the held cue's run goes
    # on to the expected line as well, and nothing learns from its end
    b = Bench(12.0, 8.0).to_follow()
    line = b.nav.expected_run_m()
    beyond = b.nav._beyond_end_m()
    _to_line(b, line - 0.9)
    ev = _end_after(b, lambda bb: _front_at(bb, beyond + 0.9), max_steps=400)
    assert 0.0 <= ev["travelled_m"] - line < 0.05 and not ev["measured"]


def test_a_cue_before_the_window_with_the_crop_beyond_where_the_plan_puts_it_is_not_a_patch():
    # the same cue with the neighbouring field right where the plan puts it for the onset: a
    # real end the plan has wrong; it ends the run as before, on its own line
    b = Bench(12.0, 8.0, **EOF_S5).to_follow()
    line = b.nav.expected_run_m()
    beyond = b.nav._beyond_end_m()
    _to_line(b, line - 0.9)
    at = b.nav.travelled_m
    ev = _end_after(b, lambda bb: _front_at(bb, at - bb.nav.travelled_m + beyond), max_steps=400)
    assert ev["travelled_m"] - line < -0.25
    assert ev["line_m"] == pytest.approx(at, abs=0.1)
    assert ev["measured"]  # the crop beyond confirms the onset: a measured end line
    assert not [d for d in b.nav.log.deferred_eof if "patch_to_m" in d]


def test_crop_again_after_a_patch_cancels_its_end_at_the_expected_line():
    # a patch whose crop resumes before the expected line: the run goes on past the expected
    # line to the real cue, not ending at the expected line on the old patch
    b = Bench(12.0, 8.0, **EOF_S5).to_follow()
    line = b.nav.expected_run_m()
    beyond = b.nav._beyond_end_m()
    _to_line(b, line - 0.9)
    while b.nav.travelled_m < line - 0.15:
        b.step(_front_at(b, beyond + 0.9), frames_every=FPS_EVERY)
    assert b.nav.state is NavState.FOLLOW and b.nav._patch_line_m is not None
    _to_line(b, line + 0.2)  # the stand again, past the expected line
    assert b.nav.state is NavState.FOLLOW and b.nav._patch_line_m is None


# ---------------------------------------------------------------- a real end the plan has wrong (eof.consistent_window_m)
def _plan_off_by(b: Bench, short_m: float, beyond_extra_m: float = 0.0) -> tuple[float, dict]:
    """The field ends ``short_m`` before the expected line (a turn placed the run's start that
    much along); the crop beyond stands ``beyond_extra_m`` farther than the plan puts it."""
    line = b.nav.expected_run_m()
    real = line - short_m
    beyond = b.nav._beyond_end_m()
    _to_line(b, real)
    ev = _end_after(b, lambda bb: _front_at(bb, real - bb.nav.travelled_m + beyond + beyond_extra_m),
                    max_steps=400)
    return real, ev


def test_crop_beyond_confirming_the_onset_ends_the_run_before_the_plan_window():
    past = {}
    for w in (1.0, 0.0):
        b = Bench(12.0, 8.0, **{"eof.consistent_window_m": w}).to_follow()
        real, ev = _plan_off_by(b, 1.2)
        past[w] = ev["travelled_m"] - real
        assert ev["line_m"] == pytest.approx(real, abs=0.07)
    assert past[1.0] < 0.35  # three frames of the crop beyond
    assert past[0.0] > 0.6  # rejected as early until the plan's window


def test_crop_beyond_off_the_plan_by_more_than_far_agree_opens_no_wider_window():
    # a hole in the stand with crop beyond 0.35 m off the neighbour's distance: not confirmed
    b = Bench(12.0, 8.0, **EOF_S5).to_follow()
    real, ev = _plan_off_by(b, 1.2, beyond_extra_m=0.35)
    assert ev["travelled_m"] - real > 0.6
    assert b.nav.log.rejected_eof


def test_straight_ahead_cue_in_the_untrusted_map_window_needs_the_corridor_too():
    # the untrusted map puts the end line 0.8 m before the plan's (which opens the cue window
    # there): vision's straight-ahead cue alone does not end the run inside that window either
    b = Bench(12.0, 8.0).to_follow()
    nav = b.nav
    exp = nav.expected_run_m()
    while nav.travelled_m < exp - 0.95:
        b.step(IN_CROP)
    assert not nav.map_trusted()
    nav._map_end_m = exp - 0.8  # frozen within the last metre
    while nav.travelled_m < exp - 0.03 and nav.state is NavState.FOLLOW:
        b.step(AHEAD_JUMPS)
    assert nav.state is NavState.FOLLOW and nav.log.deferred_eof
    assert b.until(NavState.END_OF_FIELD, AHEAD_JUMPS, max_steps=40)  # past the expected line, alone
    assert nav.log.eof_events[-1]["travelled_m"] >= exp


# ---------------------------------------------------------------- crop left beyond the run's end (eof.leftover_margin_m)
def _short_run_end(crop_after_m: float, before_m: float = 0.3, **overrides) -> tuple[float, dict]:
    """A run the confirmed cue cannot end (eof.min_run_m past its length, as a late lap's
    short run): the stand ends ``before_m`` before the expected line; crop stands
    ``crop_after_m`` beyond the end, nearer than the neighbouring field (2 m gap)."""
    b = Bench(4.0, 8.0, **{"eof.min_run_m": 6.0, **EOF_S5, **overrides}).to_follow()
    exp = b.nav.expected_run_m()
    real = exp - before_m
    _to_line(b, real)
    ev = _end_after(b, lambda bb: _front_at(bb, real - bb.nav.travelled_m + crop_after_m), max_steps=400)
    return real, ev


def test_crop_beyond_nearer_than_the_neighbour_but_past_the_run_end_lets_the_onset_end_it():
    real, ev = _short_run_end(1.6)  # crop 1.6 m past the end: 1.3 m past the expected line
    assert ev["source"] == "vision" and ev["predicted"]
    assert ev["line_m"] == pytest.approx(real, abs=0.1) and ev["travelled_m"] - real < 0.3  # 2 frames
    real, ev = _short_run_end(1.2, **{"eof.leftover_margin_m": -1.0})
    assert ev["source"] == "odometry" and ev["travelled_m"] - real > 0.5


def test_the_run_end_bound_is_the_expected_line_plus_the_margin_where_the_crop_beyond_stands():
    # far lines place the end line `_beyond_end_m` before the crop seen: crop standing less
    # than leftover_margin_m past the expected line is a hole in this run's stand (test_eof
    # pins the detector's side of the bound)
    b = Bench(12.0, 8.0, **EOF_S5).to_follow()
    exp = b.nav.expected_run_m()
    bound = b.nav._past_run_m(exp)
    assert bound == pytest.approx(exp + b.cfg.eof.leftover_margin_m - b.planner.gap_m * b.nav.odo_scale)
    assert Bench(12.0, 8.0, **{"eof.leftover_margin_m": -1.0}).to_follow().nav._past_run_m(exp) == np.inf


def test_crop_beyond_that_jumps_metres_from_frame_to_frame_is_no_patch():
    # the same early cue, but the "crop beyond" jumps about by 1.5 m from frame to frame (no
    # fixed thing): the confirmed cue ends the run on its own line, as before (with
    # eof.held_line_to_window, packaged, such crop beyond confirms nothing: the run goes on to
    # the expected line, test_no_crop_beyond_...)
    b = Bench(12.0, 8.0, **EOF_S5, **{"eof.held_line_to_window": False}).to_follow()
    line = b.nav.expected_run_m()
    beyond = b.nav._beyond_end_m()
    _to_line(b, line - 0.9)

    def wild(bb):  # frame by frame (a frame every FPS_EVERY steps)
        return _front_at(bb, beyond + (0.9 if (bb.frame // FPS_EVERY) % 2 else 2.4))

    ev = _end_after(b, wild, max_steps=400)
    assert ev["travelled_m"] - line < -0.25 and ev["line_m"] - line < -0.8
    assert not [d for d in b.nav.log.deferred_eof if "patch_to_m" in d]


# ---------------------------------------------------------------- the corridor's front is a stand, not a crop pixel
@dataclass(frozen=True)
class MaskObs(ColObs):
    mask: np.ndarray | None = None


def _mask_obs(mask: np.ndarray) -> MaskObs:
    from wheatnav.vision.observe import column_extents

    top, bot = column_extents(mask)
    # vision's own straight-ahead front stays at the image bottom too (the probe's frames)
    return MaskObs(bottom_rows=bot, top_rows=top, mask=mask)


IN_CROP_MASK = _mask_obs(np.full((H, W), 255, np.uint8))


def _beyond_with_shadow_outline(b: Bench, ahead_of_bar_m: float) -> MaskObs:
    """Past the end on a wide headland path: the neighbouring field's stand ``ahead_of_bar_m``
    in front of the bar (a solid block from its foot up to the image top, as vision's masks show a
    far stand under the horizon), and 6 rows of false crop at the image
    bottom (the outline of the vehicle's shadow on the bare path, a weed tuft): each column's
    lowest crop pixel is at the image bottom."""
    cam = b.nav.camera
    row, _ = cam.ground_to_pixel(np.array([b.vp.cutter_forward_m + ahead_of_bar_m]), np.array([-0.5]))
    r = int(round(float(row[0])))
    assert 70 <= r < H - 40
    m = np.zeros((H, W), np.uint8)
    m[: r + 1] = 255
    m[H - 6 :] = 255
    return _mask_obs(m)


@pytest.mark.parametrize("min_height_m", [0.3, 0.0])
def test_false_crop_at_the_image_bottom_does_not_hide_the_crop_beyond(min_height_m):
    # session 6 probe, 4 m gap: the shadow outline at the image bottom held the corridor's front
    # at its in-crop baseline for 2.4 m past the real end (lowest crop pixel per column)
    b = Bench(**{"eof.front_min_height_m": min_height_m}).to_follow()
    line = b.nav.expected_run_m()
    beyond = b.nav._beyond_end_m()
    while b.nav.travelled_m < line - 1e-9:
        b.step(IN_CROP_MASK, frames_every=FPS_EVERY)
    ev = _end_after(b, lambda bb: _beyond_with_shadow_outline(bb, line - bb.nav.travelled_m + beyond),
                    max_steps=2000)
    late = ev["travelled_m"] - line
    if min_height_m > 0:
        assert ev["predicted"] and ev["reason"] == "distance_jump" and ev["source"] == "vision"
        assert late < 0.15
    else:
        assert late > 0.5  # the behaviour this guards against: odometry's overrun ends it


@pytest.mark.parametrize("on", [True, False])
def test_crop_beyond_placing_the_line_while_a_cue_holds_measures_the_end(on):
    # 09:00, 10 % slip, the south-west corner: the field ends 0.25 m past the expected line (wheel
    # slip), the remaining stand seen side-on leaves the corridor 0.85 m before that, so the cue's
    # onset lies before the early window and is confirmed inside it; its first frame sees the
    # neighbouring field's front only in part (a metre nearer), so no crop beyond confirms the onset
    # and the cue is held. On the later frames the neighbour stands where the plan puts it for the
    # real end: eof.held_far_line takes that line (a measured end) instead of the expected one
    b = Bench(12.0, 8.0, **{"eof.held_far_line": on}).to_follow()
    line = b.nav.expected_run_m()
    real = line + 0.25
    beyond = b.nav._beyond_end_m()
    _to_line(b, real - 0.85)
    assert b.nav.travelled_m < _window_start(b)
    first = []

    def frame(bb):
        ahead = (real - bb.nav.travelled_m) / bb.nav.odo_scale + beyond
        first.append(bb.nav.travelled_m)
        return _front_at(bb, ahead - 1.0 if len(first) <= FPS_EVERY else ahead)

    ev = _end_after(b, frame, max_steps=400)
    assert [d for d in b.nav.log.deferred_eof if "patch_to_m" in d]  # the cue was held first
    if on:
        assert ev["measured"] and ev["line_m"] == pytest.approx(real, abs=0.05)
        assert 0.0 <= ev["travelled_m"] - ev["line_m"] < 0.04
        assert b.nav._eof_offset_m < 0.05 and b.nav._loc_along  # the frame learns from it
    else:
        assert not ev["measured"] and 0.0 <= ev["travelled_m"] - line < 0.04  # 0.25 m short
        assert b.nav._loc_along == []


def test_crop_beyond_nearer_than_the_onset_places_no_line_for_a_held_cue():
    # a hole in the stand with crop beyond it, nearer than the plan puts the neighbour for the
    # onset (0.8 m): no end line, the held cue goes on to the expected line as before
    b = Bench(12.0, 8.0).to_follow()
    line = b.nav.expected_run_m()
    _to_line(b, _window_start(b) - 0.3)
    at = b.nav.travelled_m
    ev = _end_after(b, lambda bb: _front_at(bb, at + 1.2 - bb.nav.travelled_m), max_steps=400)
    assert b.nav.log.rejected_eof and b.nav.eof.track.far
    assert not ev["measured"] and 0.0 <= ev["travelled_m"] - line < 0.04


# ---------------------------------------------------------------- the frame along the run under wheel slip (localise.along_cue_sigma_m)
def _along(nav) -> float:
    h = nav.run.heading_rad
    return nav.pose.x_m * math.cos(h) + nav.pose.y_m * math.sin(h)


@pytest.mark.parametrize("sigma,beyond_crop", [(0.1, True), (0.0, True), (0.1, False)])
def test_under_wheel_slip_a_confirmed_end_moves_the_frame_by_odometry_s_share_of_the_error(sigma, beyond_crop):
    # A learnt odometry scale of 1.05 (wheel slip) and the field's end 0.3 m before the expected
    # line by odometry, the neighbouring field beyond it where the plan puts it: the odometry's
    # uncertainty over the run, (scale - 1) x distance driven (~0.3 m with the scale learnt at this
    # end), outweighs a confirmed line's along_cue_sigma_m (0.1 m): the frame takes ~90 % of the
    # 0.3 m; the session-3 rule (sigma 0 = off) moves it 0.7 x (0.3 - 0.25) = 3.5 cm. With nothing
    # beyond (no crop confirms the onset: a patch, false crop) the session-3 rule as well.
    b = Bench(12.0, 8.0, **{"localise.along_cue_sigma_m": sigma}).to_follow()
    nav = b.nav
    nav.odo_scale = 1.05
    real = nav.expected_run_m() - 0.3
    beyond = nav._beyond_end_m()
    _to_line(b, real)
    before, tr0 = _along(nav), nav.travelled_m
    ev = _end_after(b, lambda bb: _front_at(bb, (real - bb.nav.travelled_m) / bb.nav.odo_scale + beyond)
                    if beyond_crop else FIELD_END)
    assert ev["measured"] and ev["line_m"] == pytest.approx(real, abs=0.07)
    moved = _along(nav) - before - (nav.travelled_m - tr0) / nav.odo_scale  # less what was driven meanwhile
    d = nav._loc_along[-1]
    assert d == pytest.approx(-0.3, abs=0.07)
    lc = nav.config.localise
    if sigma > 0 and beyond_crop:
        s_odo = (nav.odo_scale - 1.0) * ev["travelled_m"]
        assert 0.25 < s_odo < 0.35
        assert moved == pytest.approx(-d * s_odo ** 2 / (s_odo ** 2 + sigma ** 2), abs=0.01)
        assert moved > 0.22
    else:
        assert moved == pytest.approx(lc.along_gain * max(0.0, -d - lc.along_deadband_m), abs=0.01)
        assert moved < 0.06


@pytest.mark.parametrize("on", [True, False])
def test_false_crop_holding_the_corridor_past_the_end_the_crop_beyond_places_the_line(on):
    # 12:00, 5 % slip, seed 7: bright straw and stubble at the image bottom held the corridor's
    # front at the bar until it was 0.7 m past the end (0.9 m there; a 3 m gap here keeps the
    # neighbour a distance jump away); then the front jumps to the neighbouring
    # field, which stands where the plan puts it for the real end. eof.late_far_line: once the
    # cue is confirmed its three steady frames of crop beyond are the end line (measured), and
    # the turn is placed from it (the offset bound does not apply); off: the onset's line
    b = Bench(gap_m=3.0, **{"eof.late_far_line": on}).to_follow()
    real = b.nav.expected_run_m()
    beyond = b.nav._beyond_end_m()
    assert beyond == pytest.approx(3.0)
    _to_line(b, real + 0.7)
    ev = _end_after(b, lambda bb: _front_at(bb, (real - bb.nav.travelled_m) / bb.nav.odo_scale + beyond))
    assert ev["reason"] == "distance_jump" and ev["measured"]
    past = ev["travelled_m"] - real
    assert 0.9 < past < 1.1  # confirmed on the third frame: beyond the offset bound (0.77 m)
    if on:
        assert ev["late_far_line_m"] == pytest.approx(real, abs=0.05)
        assert b.nav._eof_offset_m == pytest.approx(past, abs=0.05)
    else:
        assert "late_far_line_m" not in ev and ev["line_m"] == pytest.approx(real + 0.76, abs=0.07)
        assert b.nav._eof_offset_m < 0.35


@pytest.mark.parametrize("on", [True, False])
def test_a_late_straight_ahead_end_takes_a_single_frame_s_crop_beyond_where_the_plan_puts_the_line(on):
    # 09:00, 10 % slip, lap 3 south: false crop held the corridor until the bar was 0.8 m past the
    # end; vision's straight-ahead front had jumped two frames before, and past the expected line
    # it ends the run alone on the corridor's first cue frame, whose crop beyond puts the line
    # where the plan does (two of three agree): the end line is there, not at the late onset
    b = Bench(gap_m=3.0, **{"eof.late_far_line": on}).to_follow()
    real = b.nav.expected_run_m()
    beyond = b.nav._beyond_end_m()
    _to_line(b, real + 0.55)
    for _ in range(2 * FPS_EVERY):
        b.step(AHEAD_JUMPS, frames_every=FPS_EVERY)
    assert b.nav.state is NavState.FOLLOW
    ev = _end_after(b, lambda bb: _front_at(bb, (real - bb.nav.travelled_m) / bb.nav.odo_scale + beyond))
    assert ev["measured"] and len(b.nav.eof.track.far) == 1
    past = ev["travelled_m"] - real
    assert 0.75 < past < 1.0
    if on:
        assert ev["late_far_line_m"] == pytest.approx(real, abs=0.05)
        assert b.nav._eof_offset_m == pytest.approx(past, abs=0.05)
    else:
        assert "late_far_line_m" not in ev and ev["line_m"] > real + 0.5
        assert b.nav._eof_offset_m < 0.35


@pytest.mark.parametrize("on", [True, False])
def test_a_straight_ahead_cue_from_before_the_window_is_held_and_the_crop_beyond_places_the_line(on):
    # 16:00, 10 % slip, lap 2 south: the field ends 0.25 m past the expected line; vision's
    # straight-ahead front jumps 1.35 m before the end (the corner's stand seen side-on), its cue
    # is confirmed inside the window and withheld until the corridor cues too; the corridor's
    # first cue frame shows no crop, the next ones the neighbouring field where the plan puts it
    # for the real end. eof.held_ahead_cue: the straight-ahead cue's early onset is held like the
    # corridor's, and the crop beyond then places the line (eof.held_far_line); off: the run
    # ends at the window's start, 1 m short, unmeasured
    # (a 1 m early window leaves the frames for three steady ones before the expected line)
    b = Bench(12.0, 8.0, gap_m=3.0, **{"eof.held_ahead_cue": on, "eof.plan_window_m": 1.0}).to_follow()
    line = b.nav.expected_run_m()
    real = line + 0.25
    beyond = b.nav._beyond_end_m()
    _to_line(b, real - 1.35)
    while b.nav.travelled_m < real - 0.95:
        b.step(AHEAD_JUMPS, frames_every=FPS_EVERY)
    assert b.nav.state is NavState.FOLLOW and b.nav.log.deferred_eof  # withheld: the corridor holds crop
    seen = []

    def frame(bb):
        seen.append(bb.nav.travelled_m)
        if len(seen) <= FPS_EVERY:
            return FIELD_END  # no crop in the corridor on its first cue frame
        return _front_at(bb, (real - bb.nav.travelled_m) / bb.nav.odo_scale + beyond)

    ev = _end_after(b, frame, max_steps=400)
    if on:
        assert ev["measured"] and ev["line_m"] == pytest.approx(real, abs=0.05)
        assert 0.0 <= ev["travelled_m"] - ev["line_m"] < 0.04
    else:
        assert not ev["measured"] and ev["travelled_m"] < line - 0.3


@pytest.mark.parametrize("on", [True, False])
def test_the_corridor_s_own_line_ends_a_run_the_early_straight_ahead_cue_would_hold(on):
    # 16:00, 10 % slip, lap 2 east: vision's straight-ahead cue holds from 0.85 m before the end
    # (withheld while the corridor shows crop); the corridor cues at the real end, the neighbouring
    # field where the plan puts it for that onset: its line is the measurement. With
    # eof.held_ahead_cue the straight-ahead cue's early onset is no measurement (held to the
    # expected line) -- but not over the corridor's own measured line on the same frame; off,
    # that onset is judged as before (ended at the window's start, unmeasured, 0.75 m short;
    # a 1 m early window)
    b = Bench(12.0, 8.0, gap_m=3.0, **{"eof.held_ahead_cue": on, "eof.plan_window_m": 1.0}).to_follow()
    line = b.nav.expected_run_m()
    real = line - 0.25
    beyond = b.nav._beyond_end_m()
    _to_line(b, real - 0.85)
    while b.nav.travelled_m < real:
        b.step(AHEAD_JUMPS, frames_every=FPS_EVERY)
    assert b.nav.state is NavState.FOLLOW and b.nav.log.deferred_eof
    ev = _end_after(b, lambda bb: _front_at(bb, (real - bb.nav.travelled_m) / bb.nav.odo_scale + beyond))
    if on:
        assert ev["measured"] and ev["predicted"] and ev["line_m"] == pytest.approx(real, abs=0.07)
        assert 0.0 <= ev["travelled_m"] - real < 0.15
    else:
        assert not ev["measured"] and ev["line_m"] < real - 0.7
