"""Coverage planner: the clockwise spiral covers the field, turns stay inside and end on the next run."""

import math

import pytest
from shapely.geometry import Polygon
from shapely.ops import unary_union

from wheatnav.camera.model import Pose2D
from wheatnav.nav.planner import RectSpiralPlanner, run_corridor
from wheatnav.sim.vehicle import VehicleParams, arc_step, cutter_segment, footprint

VP = VehicleParams()


def test_runs_follow_the_paper_pattern():
    p = RectSpiralPlanner(20.0, 12.0, 2.0, VP, overlap_m=0.1)
    runs = p.runs()
    assert [r.side for r in runs[:5]] == ["south", "west", "north", "east", "south"]
    assert runs[0].heading_rad == pytest.approx(math.pi)
    assert runs[0].start_xy == pytest.approx((20.0, 0.5))  # lower right corner, bar overlapping 10 cm
    assert runs[0].length_m == pytest.approx(20.0)
    assert runs[1].length_m == pytest.approx(12.0 - 1.1)
    # Each consecutive run is a right (clockwise) turn.
    for a, b in zip(runs, runs[1:], strict=False):
        d = (b.heading_rad - a.heading_rad + math.pi) % (2 * math.pi) - math.pi
        assert d == pytest.approx(-math.pi / 2)
    start = p.start_pose()
    bar = cutter_segment(VP, start)
    assert bar[:, 0] == pytest.approx([20.0, 20.0]) and sorted(bar[:, 1]) == pytest.approx([-0.1, 1.1])


@pytest.mark.parametrize("size", [(20.0, 12.0), (9.0, 7.3), (5.0, 5.0)])
def test_planned_strips_cover_the_whole_field(size):
    p = RectSpiralPlanner(*size, 2.0, VP, overlap_m=0.1)
    strips = unary_union([Polygon(run_corridor(r, VP)) for r in p.runs()])
    assert p.field.difference(strips).area < 1e-6
    # Double coverage of the plan is the 10 cm overlaps (and the last narrow strip).
    total = sum(Polygon(run_corridor(r, VP)).intersection(p.field).area for r in p.runs())
    assert (total - p.field.area) / p.field.area < 0.12
    assert p.remaining_area_m2(len(p.runs()) - 1) == 0.0


def _end_pose(m):
    q = Pose2D(0.0, 0.0, 0.0)
    for sg in m.segments:
        q = arc_step(q, sg.distance_m, math.tan(math.radians(sg.steer_deg)) / VP.wheelbase_m)
    return q


@pytest.mark.parametrize("heading_offset_deg", [0.0, 4.0, -4.0])
def test_turns_end_on_the_next_run_inside_field_and_gap(heading_offset_deg):
    p = RectSpiralPlanner(20.0, 12.0, 2.0, VP, overlap_m=0.1, margin_m=0.15)
    runs = p.runs()
    for i in range(5):
        m = p.turn(runs[i], runs[i + 1], end_ahead_m=VP.cutter_forward_m - 0.2,
                   heading_offset_rad=math.radians(heading_offset_deg))
        assert m.inside, (i, m.name, m.outside_area_m2)
        q = _end_pose(m)
        assert (q.x_m, q.y_m) == pytest.approx((m.end_local.x_m, m.end_local.y_m), abs=0.002)
        total = math.degrees(q.heading_rad) + heading_offset_deg
        assert total == pytest.approx(-90.0, abs=1e-6)
        # No uncut corner: the bar starts 15 cm back inside the strip just cut, its outer end
        # 10 cm beyond the run's end line (run frame: f along the run, l to its left).
        psi = math.radians(heading_offset_deg)
        c, s = math.cos(psi), math.sin(psi)
        fx, ly = c * q.x_m - s * q.y_m, s * q.x_m + c * q.y_m
        bar_f = fx + VP.cutter_left_m  # heading -90 deg in the run frame: the vehicle's left is +f
        bar_l = ly - VP.cutter_forward_m
        end_line_f = VP.cutter_forward_m - 0.2
        assert bar_f + 0.6 == pytest.approx(end_line_f + 0.1, abs=0.002)
        assert bar_l == pytest.approx(VP.cutter_left_m - 0.6 + 0.15, abs=0.002)


def test_narrow_gap_reports_outside():
    p = RectSpiralPlanner(20.0, 12.0, 0.3, VP, clearance_m=0.0)
    m = p.turn(p.runs()[0], p.runs()[1], VP.cutter_forward_m - 0.2)
    assert not m.inside and m.outside_area_m2 > 0.01


def test_bad_field_raises():
    with pytest.raises(ValueError, match="field"):
        RectSpiralPlanner(0.0, 5.0, 2.0, VP)


@pytest.mark.parametrize("target", [(0.0, 0.2, 0.0), (0.0, -0.3, 0.0), (0.1, -0.1, -5.0), (0.0, 0.05, 3.0),
                                    (0.0, 0.8, 0.0)])
def test_shift_ends_on_the_target_with_reverse_arcs_and_a_forward_straight(target):
    p = RectSpiralPlanner(20.0, 12.0, 2.0, VP)
    goal = Pose2D(target[0], target[1], math.radians(target[2]))
    m = p.shift(goal)
    assert m is not None and m.name == "shift"
    q = _end_pose(m)
    assert (q.x_m, q.y_m) == pytest.approx((goal.x_m, goal.y_m), abs=0.005)
    assert math.degrees(q.heading_rad) == pytest.approx(target[2], abs=0.05)
    # Never an arc into the crop ahead: arcs only in reverse, at full lock; then straight forward.
    arcs = [sg for sg in m.segments if sg.steer_deg != 0.0]
    assert all(sg.distance_m < 0 and abs(sg.steer_deg) == VP.max_steer_deg for sg in arcs)
    assert m.segments[-1].steer_deg == 0.0 and m.segments[-1].distance_m > 0
    # The S is short: a 20 cm shift backs up about a metre.
    if target == (0.0, 0.2, 0.0):
        assert sum(abs(sg.distance_m) for sg in m.segments) == pytest.approx(1.84, abs=0.05)


def test_shift_too_far_or_near_the_boundary():
    p = RectSpiralPlanner(20.0, 12.0, 2.0, VP, clearance_m=0.3)
    assert p.shift(Pose2D(0.0, 3.0, 0.0)) is None  # beyond two quarter circles at full lock
    # At the start of run 1 (heading north by the west edge, rear axle in the gap), backing
    # up 1.2 m for a 30 cm shift leaves field + gap; 5 cm fits.
    pose = Pose2D(-0.5 - VP.cutter_left_m, 1.1 - 0.15 - VP.cutter_forward_m, math.pi / 2)
    allowed = p.allowed_in_frame(pose)
    assert not p.shift(Pose2D(0.0, -0.3, 0.0), allowed).inside
    assert p.shift(Pose2D(0.0, 0.05, 0.0), allowed).inside
    assert p.allowed_in_frame(pose, 0.2).area < allowed.area


def _planned_cut_twice(p):
    """Field area under two or more planned bar corridors / field area (geometric, no loop)."""
    polys = [Polygon(run_corridor(r, VP)).intersection(p.field) for r in p.runs()]
    union = unary_union(polys)
    # the plan covers the whole field but for the corner block a short gap leaves at the start
    missed = p.start_inset_m * p.runs()[0].strip_m
    assert p.field.difference(union).area == pytest.approx(missed, abs=1e-6)
    return (sum(q.area for q in polys) - union.area) / p.field.area


@pytest.mark.parametrize(("size", "old", "new"), [
    ((30.0, 8.0), 0.1422, 0.0786),   # last strip 0.3 m: spread onto lap 1 (0.45 m overhang)
    ((40.0, 6.0), 0.1485, 0.0772),   # last strip 0.5 m
    ((20.0, 12.0), 0.0702, 0.0702),  # the demo field: last strip 1.0 m, plan unchanged
    ((25.0, 9.5), 0.0935, 0.0935),   # 0.7 m: not a sliver, unchanged
    ((15.0, 15.0), 0.0676, 0.0676),
])
def test_spreading_the_remainder_cuts_less_twice(size, old, new):
    fixed = RectSpiralPlanner(*size, 2.0, VP, spread_remainder=False)
    spread = RectSpiralPlanner(*size, 2.0, VP)
    assert _planned_cut_twice(fixed) == pytest.approx(old, abs=5e-4)
    assert _planned_cut_twice(spread) == pytest.approx(new, abs=5e-4)
    if old == new:
        assert spread.runs() == fixed.runs()  # bit for bit: the demo and the matrix unchanged
        return
    runs = spread.runs()
    # Never less overlap into the crop than configured; the extra is only on lap 1's runs
    # along the last strip's axis, the last strip one overlap narrower than a swath.
    assert all(r.overlap_m >= 0.1 - 1e-12 for r in runs)
    assert {r.side for r in runs if r.overlap_m > 0.1 + 1e-9} == {"south", "north"}
    assert all(r.lap == 1 for r in runs if r.overlap_m > 0.1 + 1e-9)
    assert runs[-1].strip_m == pytest.approx(1.0, abs=1e-9)
    # The overhanging body stays inside the gap less the clearance (0.5 m body beside the
    # bar's centre line, 0.4 m beyond its outer end).
    assert all(r.overlap_m + 0.4 <= 2.0 - 0.3 + 1e-9 for r in runs)
    assert spread.remaining_area_m2(len(runs) - 1) == 0.0
    assert spread.remaining_area_m2(0) == pytest.approx(size[0] * (size[1] - (1.2 - runs[0].overlap_m)))


def test_spreading_over_every_run_would_not_help():
    # 30 x 8 m needs 8 strips across either way; a uniform 1.0 m swath moves the sliver's
    # stubble into every run's overlap: 14.0 % against 14.2 %, 7.9 % with the first-lap overhang.
    uniform = RectSpiralPlanner(30.0, 8.0, 2.0, VP, overlap_m=0.2, spread_remainder=False)
    assert _planned_cut_twice(uniform) == pytest.approx(0.140, abs=5e-4)


def test_spreading_is_limited_by_the_gap():
    p = RectSpiralPlanner(30.0, 8.0, 1.5, VP)  # room: 1.5 - 0.3 - 0.4 = 0.8 m of overlap
    assert p.runs()[0].overlap_m == pytest.approx(0.45)
    p = RectSpiralPlanner(30.0, 8.0, 1.0, VP)  # room 0.3 m
    assert p.runs()[0].overlap_m == pytest.approx(0.3)
    assert _planned_cut_twice(p) == pytest.approx(0.1058, abs=5e-4)


@pytest.mark.parametrize("gap", [1.0, 1.5, 1.7, 2.0, 4.0])
def test_start_pose_is_inside_field_and_gap(gap):
    p = RectSpiralPlanner(20.0, 12.0, gap, VP)
    start = p.start_pose()
    body = footprint(VP, start)
    inner = p.allowed.buffer(-p.clearance_m + 1e-9, join_style="mitre")
    assert inner.contains(body)
    bar = cutter_segment(VP, start).mean(axis=0)
    # The bar starts at the corner when the body behind it (1.7 m) fits the gap less the
    # clearance, else that much into the crop; run 0 starts there.
    inset = max(0.0, 1.7 - (gap - 0.3))
    assert p.start_inset_m == pytest.approx(inset, abs=1e-9)
    assert bar[0] == pytest.approx(20.0 - inset)
    assert p.runs()[0].start_xy[0] == pytest.approx(20.0 - inset)
    assert p.runs()[0].length_m == pytest.approx(20.0 - inset)


def test_a_gap_too_narrow_for_the_turns_is_named_in_one_line():
    msg = RectSpiralPlanner(20.0, 12.0, 1.0, VP).headland_problem()
    assert msg is not None and "\n" not in msg
    assert "1 m gap" in msg and "about 1.2 m" in msg and "by hand" in msg
    assert RectSpiralPlanner(20.0, 12.0, 1.2, VP).headland_problem() is None
    assert RectSpiralPlanner(20.0, 12.0, 2.0, VP).headland_problem() is None


def test_a_turn_that_fits_beats_a_shorter_one_that_leaves():
    # At 1.3 m the shortest full-lock turn leaves field + gap less clearance by 36 cm^2 and
    # a wider one (R = 1.39 m) fits: the one that fits is taken.
    p = RectSpiralPlanner(20.0, 12.0, 1.3, VP)
    rs = p.runs()
    for i in range(4):
        m = p.turn(rs[i], rs[i + 1], VP.cutter_forward_m)
        assert m.inside and m.outside_area_m2 == 0.0, (i, m.name)
