"""Coverage planning: the paper's rectangular clockwise pattern behind a planner interface.

The robot starts at the lower right corner of a rectangular field heading west and works
inward clockwise: west along the south edge, right turn, north along the west edge, right turn,
east, south, ... lap after lap, so the standing crop is always on its right and the cut/uncut
edge runs along the outer (left) end of the cutter bar. Each run cuts a strip of
``cutter_width - overlap`` off one side of the remaining crop rectangle, until none is left.

A turn is a short manoeuvre of straight segments and full-lock arcs (forward-right and
reverse-left both rotate the vehicle clockwise) chosen so that the next run starts with the
bar inside the strip just cut (no uncut corner) and the vehicle footprint stays inside
field + gap. All geometry is shapely.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

import numpy as np
from shapely import affinity, prepared
from shapely.geometry import MultiPoint, Polygon, box
from shapely.ops import unary_union

from wheatnav.camera.model import Pose2D
from wheatnav.sim.vehicle import VehicleParams, arc_step, cutter_segment, footprint

SIDES = ("south", "west", "north", "east")
_HEADING = {"south": math.pi, "west": math.pi / 2, "north": 0.0, "east": -math.pi / 2}


@dataclass(frozen=True)
class Run:
    """One straight run along a side of the remaining crop rectangle (world metres).

    Attributes
    ----------
    index, lap : int
        Run number (0-based) and lap number (1-based).
    side : str
        Side of the remaining rectangle being cut ("south", "west", "north", "east").
    heading_rad : float
        Driving direction.
    start_xy, end_xy : tuple of float
        Where the bar's centre enters and leaves the remaining crop (on the centre line).
    outer_edge : float
        World coordinate (y for south/north, x for west/east) of the crop edge on the left.
    length_m : float
        Planned length of crop along the run.
    strip_m : float
        Depth of crop this run cuts (the remaining depth if smaller than one swath).
    overlap_m : float
        How far the bar's outer end reaches beyond the crop edge on its left, metres: the
        configured overlap, more on a first-lap run that takes a narrower bite (see
        `RectSpiralPlanner`'s remainder spreading).
    """

    index: int
    lap: int
    side: str
    heading_rad: float
    start_xy: tuple[float, float]
    end_xy: tuple[float, float]
    outer_edge: float
    length_m: float
    strip_m: float
    overlap_m: float = 0.1


@dataclass(frozen=True)
class Segment:
    """One piece of a manoeuvre: constant steering, signed distance (negative = reverse)."""

    steer_deg: float
    distance_m: float
    cutter_on: bool


@dataclass(frozen=True)
class Manoeuvre:
    """A turn: segments in order, the planned end pose in the start frame, and its check."""

    segments: tuple[Segment, ...]
    end_local: Pose2D
    inside: bool
    outside_area_m2: float
    name: str


class Planner(Protocol):
    """What the navigator needs from a coverage planner."""

    def start_pose(self) -> Pose2D: ...

    def runs(self) -> tuple[Run, ...]: ...

    def turn(self, run: Run, next_run: Run, end_ahead_m: float,
             heading_offset_rad: float = 0.0) -> Manoeuvre: ...


class RectSpiralPlanner:
    """The paper's rectangular clockwise inward pattern.

    Parameters
    ----------
    length_m, width_m : float
        Field rectangle x in [0, length_m], y in [0, width_m].
    gap_m : float
        Free strip around the field the vehicle may use (turns, start).
    vehicle : VehicleParams
    overlap_m : float
        Bar overlap beyond the cut/uncut edge.
    margin_m : float
        The next run starts with the bar this far back inside the strip just cut.
    clearance_m : float
        Keep the vehicle this far inside field + gap when choosing a turn.
    spread_remainder : bool
        When the fixed swath (``cutter_width - overlap_m``) leaves a last strip narrower than
        half a swath, that strip's run re-cuts the rest of the bar's width of stubble along its
        whole length (a 30 x 8 m field: 0.3 m of crop, 0.9 m of stubble over 22 m). Then the
        spare width is given to the two first-lap runs along the same axis as overhang beyond
        the field's edge (up to the gap less ``clearance_m`` for the body, and
        ``max_first_lap_overlap_m``), so the last strip widens to one ``overlap_m`` less than a
        swath (stubble on both its sides: a margin on each) and the bar's spare width cuts the
        gap, not stubble. The overlap into uncut crop is never below ``overlap_m``. A last strip
        of half a swath or more is left as it is (the 20 x 12 m demo field's plan is the
        fixed-swath one). Spreading it over all runs instead does not help: every run's extra
        overlap is stubble too (30 x 8 m, a 1.0 m swath everywhere: 14.0 % planned cut twice).
    max_first_lap_overlap_m : float
        Largest overlap (bar beyond the field's edge) a first-lap run gets from the spreading:
        the navigator reads its end-of-field cue in a band from 0.3 m inside the bar's outer end
        shifted inward by the extra overlap, and keeps that band at least ~0.35 m wide.
    """

    def __init__(self, length_m: float, width_m: float, gap_m: float, vehicle: VehicleParams,
                 overlap_m: float = 0.1, margin_m: float = 0.15, clearance_m: float = 0.3,
                 spread_remainder: bool = True, max_first_lap_overlap_m: float = 0.5) -> None:
        if length_m <= 0 or width_m <= 0:
            raise ValueError(f"field {length_m!r} x {width_m!r} m: both must be > 0")
        if overlap_m >= vehicle.cutter_width_m:
            raise ValueError(f"overlap_m={overlap_m!r}: must be smaller than the cutter width")
        self.length_m = float(length_m)
        self.width_m = float(width_m)
        self.gap_m = float(gap_m)
        self.vehicle = vehicle
        self.overlap_m = float(overlap_m)
        self.margin_m = float(margin_m)
        self.clearance_m = float(clearance_m)
        self.spread_remainder = bool(spread_remainder)
        self.max_first_lap_overlap_m = float(max_first_lap_overlap_m)
        self.field = box(0.0, 0.0, self.length_m, self.width_m)
        self.allowed = self.field.buffer(self.gap_m, join_style="mitre")
        # The vehicle starts with the bar at the field's corner on run 0's line, the body behind
        # it in the gap; a gap shorter than the body behind the bar (plus the clearance) puts the
        # bar this far into the crop instead, so the start pose is inside field + gap. The corner
        # block behind it (this long, one swath wide) is left standing: cut it by hand.
        behind = vehicle.cutter_forward_m + vehicle.rear_overhang_m
        inset = behind - (self.gap_m - self.clearance_m)
        self.start_inset_m = inset if inset > 1e-6 else 0.0
        self._runs = self._plan()

    # ------------------------------------------------------------------ runs
    def _plan(self) -> tuple[Run, ...]:
        """The spiral with the configured overlap; when its last strip is a sliver, the same
        spiral again with the remainder spread onto the first lap (see the class docstring)."""
        runs = self._spiral({})
        v = self.vehicle
        swath = v.cutter_width_m - self.overlap_m
        last = runs[-1]
        spare = swath - last.strip_m
        if not self.spread_remainder or last.lap == 1 or spare <= 0.5 * swath:
            return runs
        # The last strip is cut by the run along the axis it belongs to; its spare width goes
        # to that axis's two first-lap runs as overhang beyond the field's edge, where the bar
        # cuts nothing twice. Their body must stay inside the gap less the clearance.
        sides = ("south", "north") if last.side in ("south", "north") else ("west", "east")
        body_beyond = max(0.0, v.width_m / 2.0 - (v.cutter_left_m + v.cutter_width_m / 2.0))
        room = self.gap_m - self.clearance_m - body_beyond - self.overlap_m
        # The last strip is left one overlap narrower than a swath: stubble on both its sides,
        # the last run needs a margin on its inner side too (a full-swath last strip left slivers
        # wherever the run before it had strayed: 30 x 8 m, 0.97 m^2 missed).
        extra = min((spare - self.overlap_m) / 2.0, room, self.max_first_lap_overlap_m - self.overlap_m)
        if extra <= 1e-3:
            return runs
        return self._spiral({side: self.overlap_m + extra for side in sides})

    def _spiral(self, first_lap_overlap: dict[str, float]) -> tuple[Run, ...]:
        """Runs of the clockwise inward spiral; ``first_lap_overlap`` maps a side to the bar's
        overlap beyond the field's edge on its lap-1 run (others: ``overlap_m``)."""
        v = self.vehicle
        x0, y0, x1, y1 = 0.0, 0.0, self.length_m, self.width_m
        runs: list[Run] = []
        k = 0
        while x1 - x0 > 1e-3 and y1 - y0 > 1e-3 and k < 10000:
            side = SIDES[k % 4]
            h = _HEADING[side]
            ov = first_lap_overlap.get(side, self.overlap_m) if k < 4 else self.overlap_m
            swath = v.cutter_width_m - ov
            # Centre of the bar: outer end overlap beyond the edge, bar extends inward.
            off = v.cutter_width_m / 2.0 - ov
            if side == "south":
                edge, depth, c = y0, y1 - y0, y0 + off
                s, e, length = (x1, c), (x0, c), x1 - x0
                y0 += swath
            elif side == "west":
                edge, depth, c = x0, x1 - x0, x0 + off
                s, e, length = (c, y0), (c, y1), y1 - y0
                x0 += swath
            elif side == "north":
                edge, depth, c = y1, y1 - y0, y1 - off
                s, e, length = (x0, c), (x1, c), x1 - x0
                y1 -= swath
            else:
                edge, depth, c = x1, x1 - x0, x1 - off
                s, e, length = (c, y1), (c, y0), y1 - y0
                x1 -= swath
            if k == 0 and self.start_inset_m > 0.0:
                # run 0 starts where the start pose puts the bar (see __init__)
                d = min(self.start_inset_m, length)
                s, length = (s[0] - d, s[1]), length - d
            runs.append(Run(k, k // 4 + 1, side, h, s, e, edge, length, min(depth, swath), ov))
            k += 1
        return tuple(runs)

    def runs(self) -> tuple[Run, ...]:
        return self._runs

    def start_pose(self) -> Pose2D:
        """Rear-axle pose with the bar's centre at the start of run 0 (field's lower right corner)."""
        r = self._runs[0]
        return self.pose_for_bar(r.start_xy, r.heading_rad)

    def headland_problem(self, end_ahead_m: float | None = None) -> str | None:
        """One line naming the gap and the headland the platform needs when a first-lap turn
        (the tightest: the field's border is beyond the run's end) cannot stay inside field +
        gap less ``clearance_m``; None when they all fit.

        The turns checked are the nominal ones, the bar stopped on the run's end line
        (``end_ahead_m``, default the bar's distance ahead of the rear axle). A real system
        must not start with such a plan: its turns would leave the allowed area (the
        farmer's way: cut a headland by hand first, then plan the rest with a wider gap).
        """
        ahead = self.vehicle.cutter_forward_m if end_ahead_m is None else float(end_ahead_m)

        def fits(planner: RectSpiralPlanner) -> bool:
            rs = planner.runs()
            return all(planner.turn(rs[i], rs[i + 1], ahead).inside for i in range(min(4, len(rs) - 1)))

        if fits(self):
            return None
        need = None
        for k in range(1, 31):  # 0.1 m steps, up to 3 m more
            g = self.gap_m + 0.1 * k
            if fits(RectSpiralPlanner(self.length_m, self.width_m, g, self.vehicle, self.overlap_m,
                                      self.margin_m, self.clearance_m, self.spread_remainder)):
                need = g
                break
        need_txt = f"about {need:.1f} m" if need is not None else f"more than {self.gap_m + 3.0:.1f} m"
        return (f"a {self.gap_m:g} m gap around the field is too narrow for this platform's first-lap turns "
                f"(min radius {self.vehicle.min_turn_radius_m:.2f} m, {self.clearance_m:g} m clearance): they "
                f"need a headland of {need_txt}; cut a headland by hand first (or widen the gap)")

    def pose_for_bar(self, bar_xy: tuple[float, float], heading_rad: float) -> Pose2D:
        """Rear-axle pose that puts the bar's centre at ``bar_xy`` with the given heading."""
        v = self.vehicle
        c, s = math.cos(heading_rad), math.sin(heading_rad)
        x = bar_xy[0] - c * v.cutter_forward_m + s * v.cutter_left_m
        y = bar_xy[1] - s * v.cutter_forward_m - c * v.cutter_left_m
        return Pose2D(x, y, heading_rad)

    def remaining_area_m2(self, after_run: int) -> float:
        """Crop area the plan leaves standing after run ``after_run`` (index) is done."""
        x0, y0, x1, y1 = 0.0, 0.0, self.length_m, self.width_m
        for r in self._runs[: after_run + 1]:
            swath = self.vehicle.cutter_width_m - r.overlap_m
            if r.side == "south":
                y0 += swath
            elif r.side == "west":
                x0 += swath
            elif r.side == "north":
                y1 -= swath
            else:
                x1 -= swath
        return max(x1 - x0, 0.0) * max(y1 - y0, 0.0)

    # ------------------------------------------------------------------ turns
    def turn(self, run: Run, next_run: Run, end_ahead_m: float, heading_offset_rad: float = 0.0) -> Manoeuvre:
        """Plan the right turn from the end of ``run`` into ``next_run``.

        Parameters
        ----------
        run, next_run : Run
        end_ahead_m : float
            Estimated along-track distance from the rear axle to the run's end line
            (the crop edge the bar has just passed; negative when the axle is past it).
        heading_offset_rad : float
            Vehicle heading minus the run's heading (+ CCW), e.g. from the edge line.

        Returns
        -------
        Manoeuvre
            In the frame of the vehicle at the start of the turn (x forward, y left); the
            bar's centre is taken to be on the run's centre line. ``inside`` tells whether the
            swept footprint stays inside field + gap (less ``clearance_m``).
        """
        v = self.vehicle
        R_min = v.min_turn_radius_m
        psi0 = float(heading_offset_rad)
        # Target pose of the rear axle in the run frame (f along the run, l to its left).
        # (the next run's bar reaches its overlap beyond this run's end line, its outer edge)
        f_bar = end_ahead_m + next_run.overlap_m - v.cutter_width_m / 2.0
        f_run = f_bar - v.cutter_left_m
        l_bar_front = v.cutter_left_m - v.cutter_width_m / 2.0 + self.margin_m
        l_run = l_bar_front + v.cutter_forward_m
        # The same target in the vehicle frame (rotated by -psi0 about the rear axle).
        c0, s0 = math.cos(psi0), math.sin(psi0)
        f_t = c0 * f_run + s0 * l_run
        l_t = -s0 * f_run + c0 * l_run
        total = math.pi / 2 + psi0  # clockwise rotation still to do
        th_f = -total
        allowed_local = self._allowed_local(run, end_ahead_m, psi0)
        best: tuple[tuple[bool, float], Manoeuvre] | None = None
        for R in (R_min, 1.3 * R_min, 1.7 * R_min):
            steer = math.degrees(math.atan(v.wheelbase_m / R))
            for frac in np.linspace(0.0, 1.0, 7):
                for order in ("fr_first", "rl_first"):
                    phi1 = total * frac
                    phi2 = total - phi1
                    fr = Segment(-steer, R * phi1, False)
                    rl = Segment(steer, -R * phi2, False)
                    arcs = [fr, rl] if order == "fr_first" else [rl, fr]
                    arcs = [a for a in arcs if abs(a.distance_m) > 1e-6]
                    p = Pose2D(0.0, 0.0, 0.0)
                    for a in arcs:
                        p = arc_step(p, a.distance_m, math.tan(math.radians(a.steer_deg)) / v.wheelbase_m)
                    # s1 along the start heading, s2 along the final heading th_f.
                    dx, dy = f_t - p.x_m, l_t - p.y_m
                    if abs(math.sin(th_f)) < 0.2:
                        continue
                    s2 = dy / math.sin(th_f)
                    s1 = dx - s2 * math.cos(th_f)
                    segs = []
                    if abs(s1) > 0.002:
                        segs.append(Segment(0.0, s1, False))
                    segs.extend(arcs)
                    if abs(s2) > 0.002:
                        segs.append(Segment(0.0, s2, False))
                    outside = self._outside_area(segs, allowed_local)
                    length = sum(abs(s.distance_m) for s in segs)
                    reversals = sum(1 for a, b in zip(segs, segs[1:], strict=False)
                                    if (a.distance_m > 0) != (b.distance_m > 0))
                    # Any turn that stays inside beats every one that leaves (a small area
                    # outside, cheaply weighted, once won over a longer turn that fitted).
                    cost = (outside >= 1e-3, length + 1.0 * reversals + 100.0 * outside)
                    m = Manoeuvre(tuple(segs), Pose2D(f_t, l_t, th_f), outside < 1e-3,
                                  outside, f"R={R:.2f} split={frac:.2f} {order}")
                    if best is None or cost < best[0]:
                        best = (cost, m)
        assert best is not None
        return best[1]

    def shift(self, target: Pose2D, allowed_local: Polygon | None = None) -> Manoeuvre | None:
        """Re-place the vehicle sideways: two reverse arcs at full lock (an S backwards) and a
        straight forward, ending at the rear-axle pose ``target`` given in the vehicle's frame.

        Used at the end of a turn, when the new run's edge shows the vehicle beside (or at an
        angle to) its line: the S moves it across and turns it parallel, the straight brings
        the bar back up to the crop. Only reverse arcs and a forward straight: no arc into the
        standing crop.

        Parameters
        ----------
        target : Pose2D
            Wanted rear-axle pose in the current vehicle frame (x forward, y left, metres;
            heading radians, + CCW).
        allowed_local : Polygon, optional
            Where the body and bar may go, in the same frame (`allowed_in_frame`); the
            manoeuvre's ``inside`` and ``outside_area_m2`` are checked against it.

        Returns
        -------
        Manoeuvre or None
            The shortest such manoeuvre, or None when none exists (a shift too large for the
            arcs, or a target behind the vehicle).
        """
        v = self.vehicle
        steer = v.max_steer_deg
        k = math.tan(math.radians(steer)) / v.wheelbase_m
        th = target.heading_rad
        u = np.array([math.cos(th), math.sin(th)])
        best: tuple[float, list[Segment]] | None = None
        for sign in (1.0, -1.0):
            k1 = sign * k
            # Heading: -k1*L1 + k1*L2 = th, so L2 = L1 + th/k1; both lengths >= 0.
            lens = np.linspace(0.0, 0.5 * math.pi / k, 400)
            l2s = lens + th / k1
            prev = None
            for l1, l2 in zip(lens, l2s, strict=True):
                if l2 < 0:
                    prev = None
                    continue
                p = arc_step(arc_step(Pose2D(0.0, 0.0, 0.0), -l1, k1), -l2, -k1)
                d = np.array([target.x_m - p.x_m, target.y_m - p.y_m])
                cross = u[0] * d[1] - u[1] * d[0]
                if prev is not None and (prev[0] > 0) != (cross > 0):
                    # Linear interpolation of the root between the two samples.
                    a0, l1a, l2a = prev
                    f = a0 / (a0 - cross)
                    r1 = l1a + f * (l1 - l1a)
                    r2 = l2a + f * (l2 - l2a)
                    q = arc_step(arc_step(Pose2D(0.0, 0.0, 0.0), -r1, k1), -r2, -k1)
                    s3 = float(u @ np.array([target.x_m - q.x_m, target.y_m - q.y_m]))
                    if s3 > 0.0:
                        segs = [Segment(sign * steer, -float(r1), False),
                                Segment(-sign * steer, -float(r2), False), Segment(0.0, s3, False)]
                        segs = [sg for sg in segs if abs(sg.distance_m) > 1e-3]
                        length = r1 + r2 + s3
                        if best is None or length < best[0]:
                            best = (length, segs)
                prev = (cross, l1, l2)
        if best is None:
            return None
        segs = best[1]
        outside = self._outside_area(segs, allowed_local) if allowed_local is not None else 0.0
        return Manoeuvre(tuple(segs), target, outside < 1e-3, outside, "shift")

    def allowed_in_frame(self, pose: Pose2D, extra_m: float = 0.0) -> Polygon:
        """Field + gap less ``clearance_m + extra_m`` in the frame of a vehicle at ``pose``
        (field frame; ``extra_m`` for a pose known less well, e.g. dead reckoning)."""
        allowed = self.allowed.buffer(-(self.clearance_m + extra_m), join_style="mitre")
        g = affinity.translate(allowed, -pose.x_m, -pose.y_m)
        return affinity.rotate(g, -pose.heading_rad, origin=(0, 0), use_radians=True)

    def _allowed_local(self, run: Run, end_ahead_m: float, heading_offset_rad: float = 0.0) -> Polygon:
        """Field + gap (less clearance) in the frame of the vehicle at the run's end."""
        v = self.vehicle
        ex, ey = run.end_xy
        c, s = math.cos(run.heading_rad), math.sin(run.heading_rad)
        # Nominal pose: bar centre on the centre line, rear axle end_ahead_m before the end line.
        pose = Pose2D(ex - c * end_ahead_m + s * v.cutter_left_m,
                      ey - s * end_ahead_m - c * v.cutter_left_m, run.heading_rad + heading_offset_rad)
        allowed = self.allowed.buffer(-self.clearance_m, join_style="mitre")
        g = affinity.translate(allowed, -pose.x_m, -pose.y_m)
        return affinity.rotate(g, -pose.heading_rad, origin=(0, 0), use_radians=True)

    def _outside_area(self, segs: list[Segment], allowed: Polygon) -> float:
        """Area of the swept footprint + bar outside ``allowed`` (sampled every ~0.15 m)."""
        v = self.vehicle
        prep = prepared.prep(allowed)
        p = Pose2D(0.0, 0.0, 0.0)
        outside = []
        for seg in segs:
            n = max(2, int(abs(seg.distance_m) / 0.15) + 1)
            k = math.tan(math.radians(seg.steer_deg)) / v.wheelbase_m
            for i in range(n + 1):
                q = arc_step(p, seg.distance_m * i / n, k)
                bar = cutter_segment(v, q)
                shape = MultiPoint([*footprint(v, q).exterior.coords, *map(tuple, bar)]).convex_hull
                if not prep.contains(shape):
                    outside.append(shape.difference(allowed))
            p = arc_step(p, seg.distance_m, k)
        return float(unary_union(outside).area) if outside else 0.0


def run_corridor(run: Run, vehicle: VehicleParams) -> np.ndarray:
    """Corners of the run's bar corridor (world), shape (4, 2): for truth checks and plots."""
    c, s = math.cos(run.heading_rad), math.sin(run.heading_rad)
    n = np.array([-s, c])
    hw = vehicle.cutter_width_m / 2.0
    a = np.array(run.start_xy)
    b = np.array(run.end_xy)
    return np.array([a + n * hw, b + n * hw, b - n * hw, a - n * hw])
