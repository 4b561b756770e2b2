"""The navigator's cut map as the prior of vision: end windows, edge gate and fallback."""

from __future__ import annotations

import math

import pytest
from navhelpers import FIELD_END, Bench, Obs

from wheatnav.nav.control import line_in_vehicle
from wheatnav.nav.navigator import NavState


def _trusted(b: Bench, resid=(0.02, -0.03, 0.01, 0.0)) -> Bench:
    b.nav._map_resid = list(resid)  # as if earlier runs ended by the cue agreed with the map ...
    b.nav._lat_stat = [0.02, 0.01]  # ... and their edges lay where the map has them
    assert b.nav.map_trusted()
    return b


def test_map_records_the_cut_and_predicts_the_run_end():
    b = Bench(12.0, 8.0).to_follow()
    while b.nav.travelled_m < 3.0:
        b.step(Obs())
    m = b.nav.cutmap
    # run 0 cuts the south strip: the bar's swath (1.2 m, bar centre 0.5 m right) behind the bar
    cut_m2 = float(m.cut.sum()) * m.cell_m ** 2
    assert cut_m2 == pytest.approx(1.2 * 3.0, rel=0.08)
    # the run's end by the map is the field's west boundary: the plan's length
    assert b.nav._map_end_m == pytest.approx(b.nav.plan_run_m(), abs=0.05)
    # ... used once the map has earned trust
    b.nav._map_end_m += 0.5
    assert b.nav.expected_run_m() == pytest.approx(b.nav.plan_run_m())
    _trusted(b)
    assert b.nav.expected_run_m() == pytest.approx(b.nav._map_end_m)


def test_map_biased_against_vision_is_not_trusted():
    b = Bench(12.0, 8.0).to_follow()
    b.nav._lat_stat = [0.02, 0.01]  # edges agreed
    b.nav._map_resid = [0.35, 0.3, 0.4, 0.3]  # wheel slip: vision's ends keep coming later than the map's
    assert not b.nav.map_trusted()
    b.nav._map_resid = [0.2, -0.18, 0.02, 0.25, -0.2]  # a scattered cue about an unbiased map
    assert b.nav.map_agreement()[0] == pytest.approx(0.02) and b.nav.map_trusted()


def test_untrusted_map_keeps_the_plan_windows():
    b = Bench(12.0, 8.0).to_follow()
    b.step(Obs())
    exp = b.nav.expected_run_m()
    e = b.cfg.eof
    assert b.nav.map_sigma_m() is None and not b.nav.map_trusted()
    room = b.planner.gap_m - b.cfg.turn.clearance_m - 0.5  # the turn's room past the field's border
    assert b.nav._end_windows(exp) == pytest.approx(
        (e.plan_window_m, min(exp * e.plan_overrun_frac + e.plan_overrun_m, room)), abs=0.02)


def test_trusted_map_ends_a_run_whose_cue_never_comes_near_the_map_end():
    b = _trusted(Bench(12.0, 8.0).to_follow())
    assert b.until(NavState.END_OF_FIELD, Obs(), max_steps=2000)
    ev = b.nav.log.eof_events[-1]
    assert ev["source"] == "odometry"
    w = max(b.cfg.map.min_window_m, b.cfg.map.sigma_k * b.nav.map_sigma_m())
    # bar about the cue's latency + w past the end line: far earlier than the plan's 12 % + 1 m
    # (the latency: fire_offset_m after confirmation; predict_frames frames with eof.predict_line)
    lag = b.nav._cue_latency_m()
    assert lag < b.cfg.eof.fire_offset_m
    assert ev["travelled_m"] - ev["expected_m"] == pytest.approx(lag + w, abs=0.05)


def test_trusted_map_rejects_a_cue_before_its_window():
    b = _trusted(Bench(12.0, 8.0).to_follow())
    while b.nav.travelled_m < b.nav.expected_run_m() - 0.6:
        b.step(Obs())
    for _ in range(5):
        b.step(FIELD_END)
    assert b.nav.state is NavState.FOLLOW and len(b.nav.log.rejected_eof) >= 1


def test_trusted_map_gates_vision_edges_far_from_its_edge():
    b = _trusted(Bench(12.0, 8.0).to_follow())
    while b.nav.travelled_m < 2.0:
        b.step(Obs())
    assert b.nav._map_edge is not None
    n0 = b.nav.edge.prior_rejected
    # a straw line 0.5 m left of the edge, on many frames
    for _ in range(20):
        b.step(Obs(edge_offset_m=0.5))
    assert b.nav.edge.prior_rejected - n0 >= 15
    y, a = line_in_vehicle(b.nav.edge.line, b.nav.pose)
    assert abs(y - b.nav.edge.target_offset_m) < 0.05  # still on the real edge
    # the real edge a little off is accepted
    n1 = b.nav.edge.prior_rejected
    for _ in range(5):
        b.step(Obs(edge_offset_m=0.05))
    assert b.nav.edge.prior_rejected == n1


def test_without_trust_the_same_straw_line_is_not_gated_by_the_map():
    b = Bench(12.0, 8.0).to_follow()
    while b.nav.travelled_m < 2.0:
        b.step(Obs())
    for _ in range(20):
        b.step(Obs(edge_offset_m=0.5))
    assert b.nav.edge.prior_rejected == 0


def test_trusted_map_edge_is_the_fallback_when_vision_has_none():
    b = _trusted(Bench(12.0, 8.0).to_follow())
    while b.nav.travelled_m < 2.0:
        b.step(Obs())
    fb = b.nav.fallback_edge()
    assert fb is b.nav._map_edge
    y, a = line_in_vehicle(fb, b.nav.pose)
    # run 0's edge is the field's south boundary, where the bar's outer end reaches less the overlap
    assert y + b.vp.cutter_forward_m * math.tan(a) == pytest.approx(b.nav.edge.target_offset_m, abs=0.03)


def test_trusted_map_runs_the_cutter_only_over_standing_crop():
    b = _trusted(Bench(12.0, 8.0).to_follow())
    while b.nav.travelled_m < 2.0:
        cmd = b.step(Obs())
    assert cmd.cutter_on  # crop ahead of the bar
    # drive on past the field's end with no cue: the cutter stops once the bar has left the crop
    end = b.nav.expected_run_m()
    on_past = []
    while b.nav.state is NavState.FOLLOW:
        cmd = b.step(Obs())
        if b.nav.travelled_m > end + 0.12:
            on_past.append(cmd.cutter_on)
    assert on_past and not any(on_past)
    # without trust the cutter runs as commanded to the end of the run
    b2 = Bench(12.0, 8.0).to_follow()
    end2 = b2.nav.expected_run_m()
    while b2.nav.travelled_m < end2 + 0.2:
        cmd = b2.step(Obs())
    assert cmd.cutter_on


def test_map_whose_edges_miss_vision_is_not_trusted():
    b = _trusted(Bench(12.0, 8.0).to_follow())
    b.nav._lat_stat = [0.15, 0.12, 0.2]  # side slip: the map's edges drift from vision's
    assert not b.nav.map_trusted()
    b.nav._lat_stat = [0.02, 0.01]
    b.nav._lat_diffs = [0.2] * 12  # ... or drift in this run
    assert not b.nav.map_trusted()


def test_untrusted_map_end_before_the_plan_also_opens_the_cue_window():
    # An earlier run was cut 0.8 m before its planned line (a turn placed off under slip): the
    # untrusted map's end line lies that much before the plan's; a cue near it is not early.
    b = Bench(12.0, 8.0).to_follow()
    b.step(Obs())
    nav = b.nav
    assert not nav.map_trusted()
    exp, w = nav.expected_run_m(), b.cfg.eof.plan_window_m
    nav._map_end_m = exp - 0.8
    assert not nav._cue_early(exp - 0.8 - 0.3 * w, exp, w)  # within the window of the map's line
    assert nav._cue_early(exp - 0.8 - 1.5 * w, exp, w)  # before both windows
    assert not nav._cue_early(exp - 0.5 * w, exp, w)  # the plan's window as before
    off = Bench(12.0, 8.0, **{"map.end_window_untrusted": False}).to_follow()
    off.step(Obs())
    off.nav._map_end_m = exp - 0.8
    assert off.nav._cue_early(exp - 0.8 - 0.3 * w, exp, w)
    # a map line beyond the plan's moves nothing (the late side is the odometry's overrun), nor
    # one farther before it than localise.along_max_m (the untrusted map is wrong there)
    nav._map_end_m = exp + 0.8
    assert nav._cue_early(exp - 1.5 * w, exp, w)
    far = exp - b.cfg.localise.along_max_m - 1.0
    nav._map_end_m = far
    assert nav._cue_early(far, exp, w)
    # in the loop: the cue 0.9 m before the plan's end line ends the run (the map's line is
    # frozen in the last metre before it, so the value set here stays)
    while nav.travelled_m < exp - 0.95:
        b.step(Obs())
    nav._map_end_m = exp - 0.8
    for _ in range(6):
        b.step(FIELD_END)
    assert nav.state is NavState.END_OF_FIELD and not nav.log.rejected_eof
    assert nav.log.eof_events[-1]["travelled_m"] < exp - 0.8


def test_trusted_map_end_far_from_the_plan_is_not_the_expected_end():
    # a trusted map whose end line lies 7 m before the plan's (some other cut in the corridor:
    # a turn's sweep, an overrun, an earlier run's swerve into it) does not make the expected end;
    # one 0.8 m off does. On in the packaged config (session 6: a field with no neighbour, the
    # lap-1 west run swerved into lap 2's corridor and its cut ended lap 2's run 1.8 m early)
    b = _trusted(Bench(20.0, 8.0).to_follow())
    b.step(Obs())
    nav = b.nav
    plan = nav.plan_run_m()
    nav._map_end_m = plan - 7.0
    assert nav.expected_run_m() == pytest.approx(plan)
    nav._map_end_m = plan - 0.8
    assert nav.expected_run_m() == pytest.approx(plan - 0.8)
    off = _trusted(Bench(20.0, 8.0, **{"eof.map_end_near_plan": False}).to_follow())
    off.step(Obs())
    off.nav._map_end_m = plan - 7.0
    assert off.nav.expected_run_m() == pytest.approx(plan - 7.0)


@pytest.mark.parametrize("turn_guard", [True, False])
def test_a_map_end_refused_for_the_run_does_not_place_the_turn(turn_guard):
    # the trusted map's end line 7 m before the plan's is refused for the run's end
    # (map_end_near_plan): odometry ends the run at the plan's line; the turn is placed from that
    # line too (eof.map_end_turn), not from the map's 7 m back (before: the turn planned
    # outside the field, end_ahead -6 m; no neighbour, seed 2: the next run 70 cm RMS)
    b = _trusted(Bench(20.0, 8.0, **{"eof.map_end_turn": turn_guard}).to_follow())
    b.step(Obs())
    nav = b.nav
    plan = nav.plan_run_m()
    while nav.travelled_m < plan - 6.9:
        b.step(Obs())
    nav._map_end_m = plan - 7.0  # frozen: the bar is past it
    assert nav.expected_run_m() == pytest.approx(plan)
    assert b.until(NavState.END_OF_FIELD, Obs(), max_steps=4000)
    ev = nav.log.eof_events[-1]
    assert ev["source"] == "odometry" and ev["travelled_m"] > plan
    assert nav.map_trusted() and nav._map_end_m == pytest.approx(plan - 7.0)
    assert b.until(NavState.TURN_RIGHT, FIELD_END, max_steps=400)
    end_ahead = nav.log.turns[-1]["end_ahead_m"]
    by_plan = b.vp.cutter_forward_m + (plan - nav.travelled_m) / nav.odo_scale
    if turn_guard:
        assert end_ahead == pytest.approx(by_plan, abs=0.01)
        assert nav.log.turns[-1]["inside"]
    else:
        assert end_ahead == pytest.approx(by_plan - 7.0, abs=0.01)
