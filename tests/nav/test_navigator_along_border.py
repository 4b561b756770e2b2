"""The frame's along-run error at a border end the crop beyond confirms (`localise.along_border_confirmed`)."""

from __future__ import annotations

import math

import pytest
from navhelpers import NO_CROP, Bench, follow_to_line, neighbour_ahead, step_to_end


def _along(nav) -> float:
    h = nav.run.heading_rad
    return nav.pose.x_m * math.cos(h) + nav.pose.y_m * math.sin(h)


@pytest.mark.parametrize("on", [True, False])
def test_a_border_end_the_crop_beyond_confirms_moves_the_frame_beyond_along_max(on):
    # The first run, the odometry scale not learnt yet: 10 % slip over-reads the wheels ~6 %, so
    # the field's border (the run's planned end line) comes 1.1 m of odometry past the expected
    # line (a 4 m gap leaves the late window its 12 % + 1 m). The cue and the neighbouring field beyond agree on the line there. The frame is 1.1 m
    # off along the run -- more than localise.along_max_m (1 m), which ignored it; after the turn
    # that error is sideways for the next run. With the key on the frame moves by the session-3
    # share of it (along_gain beyond along_deadband_m).
    b = Bench(12.0, 8.0, gap_m=4.0, **{"localise.along_border_confirmed": on}).to_follow()
    lc = b.cfg.localise
    real = b.nav.expected_run_m() + 1.1
    follow_to_line(b, real)
    before, t0 = _along(b.nav), b.nav.travelled_m
    ev = step_to_end(b, lambda bb: neighbour_ahead(bb, real))
    assert ev["measured"] and ev["line_m"] == pytest.approx(real, abs=0.07)
    assert b.nav._end_far_confirmed
    moved = before + (b.nav.travelled_m - t0) - _along(b.nav)
    d = ev["travelled_m"] - b.nav._eof_offset_m - b.nav.planner.runs()[0].length_m
    assert d > lc.along_max_m  # the case: beyond the old bound
    if on:
        assert b.nav._loc_along and b.nav._loc_along[-1] == pytest.approx(d, abs=0.03)
        assert moved == pytest.approx(lc.along_gain * (d - lc.along_deadband_m), abs=0.03)
    else:
        assert b.nav._loc_along == [] and abs(moved) < 1e-6


def test_a_border_end_without_the_crop_beyond_still_keeps_the_bound():
    # the same end with nothing beyond the field (no crop ahead): no second measurement says the
    # cue is right, so an along error beyond along_max_m still moves nothing
    b = Bench(12.0, 8.0, gap_m=4.0, **{"localise.along_border_confirmed": True}).to_follow()
    real = b.nav.expected_run_m() + 1.1
    follow_to_line(b, real)
    ev = step_to_end(b, lambda _: NO_CROP)
    assert ev["source"] == "vision" and not b.nav._end_far_confirmed
    assert b.nav._loc_along == []
