"""Navigator under slip: the odometry scale and slip detection."""

from __future__ import annotations

import pytest
from navhelpers import Bench


def test_odometry_scale_is_learnt_without_the_cue_latency_and_detects_slip():
    from navhelpers import FIELD_END

    from wheatnav.nav.navigator import NavState

    # No slip: the cue fires with the bar fire_offset_m past the end line: scale 1, no slip.
    b = Bench(12.0, 8.0, **{"eof.slip_deadband": 0.02, "eof.scale_without_latency": True}).to_end_of_field()
    # (the cue's confirm frames add ~8 cm on 12 m: within the dead band)
    assert b.nav.odo_scale == pytest.approx(1.0, abs=0.01)
    assert b.nav.odo_scale < 1.0 + b.cfg.eof.slip_deadband and not b.nav.slip_detected()
    # Wheels over-reading by 5 %: the field ends (the cue begins) 5 % of the run later on the
    # odometer; the scale comes from where the cue puts the end line (eof.predict_line).
    s = Bench(12.0, 8.0, **{"eof.slip_deadband": 0.02, "eof.scale_without_latency": True}).to_follow()
    s.drive_to_end(extra_m=0.05 * s.nav.plan_run_m())
    assert s.until(NavState.END_OF_FIELD, FIELD_END, max_steps=40)
    assert s.nav.odo_scale == pytest.approx(1.05, abs=0.01)
    assert s.nav.slip_detected()


def test_slip_scale_is_learnt_only_from_ends_that_are_sure():
    # Wheels over-reading by 5 %: the cue comes 5 % of the run later on the odometer.
    def learnt(run_index, over=0.05, map_end=None, **kw):
        b = Bench(12.0, 8.0, **{"map.enabled": False, **kw})
        nav = b.nav
        nav.run_index = run_index
        nav._map_end_m = map_end(nav) if map_end else None
        nav._learn_odo_scale((1.0 + over) * nav.plan_run_m() + b.cfg.eof.fire_offset_m)
        return nav.odo_scale

    # run 0 ends on the field's border (nothing cut can move that line): learnt
    assert learnt(0) == pytest.approx(1.05, abs=1e-6)
    # run 3 ends on run 0's strip: a turn placed off moves that line by decimetres (an early cue
    # at a bare or unripe patch), so without the map to confirm it the run teaches nothing ...
    assert learnt(3) == pytest.approx(1.0, abs=1e-9)
    # ... (the old rule learnt it) ...
    assert learnt(3, **{"eof.slip_from_confirmed_ends": False}) == pytest.approx(1.05, abs=1e-6)
    # ... while a map end line that agrees with the plan and the cue confirms it
    assert learnt(3, over=0.02, map_end=lambda n: n.plan_run_m() + 0.1) == pytest.approx(1.02, abs=1e-6)
    # a map end line 0.6 m short of the plan (the earlier strip was cut elsewhere): not learnt
    assert learnt(3, over=0.02, map_end=lambda n: n.plan_run_m() - 0.6) == pytest.approx(1.0, abs=1e-9)


def test_run_shorter_than_the_cue_settling_distance_ends_by_odometry_at_its_line():
    # the cue cannot fire before eof.min_run_m: a 0.8 m run ends by odometry with the bar
    # fire_offset past its planned end line (where the cue would have), not at the first cue
    from wheatnav.nav.navigator import NavState

    b = Bench(12.0, 8.0, **{"map.enabled": False})
    nav = b.nav
    b.to_follow()
    nav.runs = list(nav.runs)
    r = nav.runs[0]
    from dataclasses import replace

    nav.runs[0] = replace(r, length_m=0.8)
    assert nav.plan_run_m() + b.cfg.eof.fire_offset_m < b.cfg.eof.min_run_m
    assert b.until(NavState.END_OF_FIELD, max_steps=400)
    ev = nav.log.eof_events[-1]
    assert ev["source"] == "odometry"
    assert ev["travelled_m"] == pytest.approx(0.8 + b.cfg.eof.fire_offset_m, abs=0.04)
