"""The crop beyond from an observation that has only the straight-ahead crop-front distance
(`eof.far_from_distance`): no per-column mask extents, e.g. the paper's own cue or the
ground-truth observer."""

from __future__ import annotations

import pytest
from navhelpers import Bench, Obs, follow_to_line, neighbour_ahead, step_to_end

from wheatnav.nav.navigator import NavState

FPS_EVERY = 4  # a frame every 4th 20 Hz step: 5 frames/s, 0.12 m between frames at 0.6 m/s








@pytest.mark.parametrize("on", [True, False])
def test_a_patch_before_the_end_is_told_from_the_end_by_the_straight_ahead_crop_beyond(on):
    # 12:00, 10 % slip, ground-truth observer, the south-west corner (run 4 of every slip row):
    # wheel slip puts the field's end 0.25 m past the expected line; an unripe patch at the corner
    # takes the crop in front of the bar away 0.85 m before that end, and the nearest crop ahead is
    # then the neighbouring field, where the plan puts it for the real end. With the key on that
    # distance places the end line a second time (three steady frames): the run goes on to it
    # and ends there, measured. Off, nothing told the patch from the end: the run ended short.
    b = Bench(12.0, 8.0, **{"eof.far_from_distance": on}).to_follow()
    expected = b.nav.expected_run_m()
    real = expected + 0.25
    follow_to_line(b, real - 0.85)
    ev = step_to_end(b, lambda bb: neighbour_ahead(bb, real))
    err = ev["travelled_m"] - real
    if on:
        assert ev["source"] == "vision" and ev["measured"] and ev["predicted"]
        assert ev["line_m"] == pytest.approx(real, abs=0.05)
        assert -0.01 <= err < 0.13  # within a frame step of the real end
        assert b.nav._eof_offset_m < 0.13
    else:
        assert err < -0.2  # the behaviour this guards against: the run ends short of the end


@pytest.mark.parametrize("on", [True, False])
def test_at_the_real_end_the_straight_ahead_crop_beyond_ends_the_run_on_its_first_frame(on):
    # The end where the plan puts it, the neighbouring field beyond it: the crop beyond agrees
    # with the onset on the cue's first frame, so the run ends then (off: predict_frames frames).
    b = Bench(12.0, 8.0, **{"eof.far_from_distance": on}).to_follow()
    real = b.nav.expected_run_m()
    follow_to_line(b, real)
    first = b.nav.travelled_m
    ev = step_to_end(b, lambda bb: neighbour_ahead(bb, real))
    assert ev["measured"] and ev["predicted"]
    frames = round((ev["travelled_m"] - first) / 0.12) + 1
    assert frames == (1 if on else 2)


def test_a_hole_in_the_stand_with_crop_beyond_it_places_no_line():
    # crop again 1 m ahead of the bar (a hole, the stand's rest beyond it), far nearer than the
    # neighbour: no end line from it; the cue is rejected as early and the run goes on
    b = Bench(12.0, 8.0, **{"eof.far_from_distance": True}).to_follow()
    expected = b.nav.expected_run_m()
    follow_to_line(b, expected - 3.0)
    hole = b.nav.travelled_m
    for _ in range(40):
        b.step(Obs(crop_distance_m=hole + 1.0 - b.nav.travelled_m + b.vp.cutter_forward_m
                   - b.nav.camera.forward_m, apparent_height_px=90.0), frames_every=FPS_EVERY)
    assert b.nav.state is NavState.FOLLOW
    assert b.nav.log.rejected_eof
