"""Steering controllers: the paper's crop-centroid controller and cut-edge following.

Both return a front-wheel steering angle in degrees (+ left). The edge follower works on an
edge line kept in the odometry frame (so it survives missing frames and image latency) and
steers the rear axle along the line parallel to it that puts the cutter bar's outer end
``overlap_m`` beyond the edge (pure pursuit plus an integral term against side-slip bias).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from wheatnav.camera.model import Pose2D
from wheatnav.nav.config import CentroidConfig, EdgeConfig
from wheatnav.sim.vehicle import VehicleParams


def _wrap(a: float) -> float:
    return (a + math.pi) % (2 * math.pi) - math.pi


@dataclass(frozen=True)
class EdgeLine:
    """A ground line in the odometry frame: a point on it and its direction (radians)."""

    x_m: float
    y_m: float
    angle_rad: float


def edge_to_odom(pose: Pose2D, offset_m: float, angle_deg: float, camera_forward_m: float,
                 camera_left_m: float = 0.0) -> EdgeLine:
    """Vision edge (at the camera's foot point) to a line in the odometry frame.

    Parameters
    ----------
    pose : Pose2D
        Odometry pose of the rear axle when the frame was taken.
    offset_m : float
        Lateral offset of the edge from the camera's foot point, + left, metres
        (`wheatnav.vision.CropObservation.edge_offset_m`).
    angle_deg : float
        Edge angle vs the heading, + CCW, degrees.
    camera_forward_m, camera_left_m : float
        Camera mount relative to the rear axle centre, metres.
    """
    c, s = math.cos(pose.heading_rad), math.sin(pose.heading_rad)
    lat = camera_left_m + offset_m
    x = pose.x_m + c * camera_forward_m - s * lat
    y = pose.y_m + s * camera_forward_m + c * lat
    return EdgeLine(x, y, _wrap(pose.heading_rad + math.radians(angle_deg)))


def line_in_vehicle(line: EdgeLine, pose: Pose2D) -> tuple[float, float]:
    """The line as (lateral offset at the rear axle, + left, metres; angle vs heading, rad)."""
    rel = _wrap(line.angle_rad - pose.heading_rad)
    c, s = math.cos(pose.heading_rad), math.sin(pose.heading_rad)
    dx, dy = line.x_m - pose.x_m, line.y_m - pose.y_m
    fx, ly = c * dx + s * dy, -s * dx + c * dy
    # Intersect with the vehicle's lateral axis x = 0 along the line direction.
    if abs(math.cos(rel)) < 1e-6:
        return ly, rel
    return ly - fx * math.tan(rel), rel


class EdgeFollower:
    """Holds the bar's outer (left) end ``overlap_m`` beyond the cut/uncut edge.

    Parameters
    ----------
    vehicle : VehicleParams
    config : EdgeConfig
    overlap_m : float
    camera_forward_m, camera_left_m : float
        Camera mount relative to the rear axle (vision reports the edge relative to its foot point).
    """

    def __init__(self, vehicle: VehicleParams, config: EdgeConfig, overlap_m: float,
                 camera_forward_m: float, camera_left_m: float = 0.0) -> None:
        self.v = vehicle
        self.c = config
        self.overlap_m = overlap_m
        self.camera_forward_m = camera_forward_m
        self.camera_left_m = camera_left_m
        # Crab angle (side slip): travel direction minus heading, + left, radians. A property
        # of the vehicle on this ground, learnt while following and kept from run to run.
        self.crab_rad = 0.0
        # Whether the crab angle is used (steering, dead reckoning): the navigator switches it
        # on once slip is detected; a follower on its own uses it always.
        self.crab_active = True
        # Whether the odometry poses given to `measure` already include the crab drift (the
        # navigator's dead reckoning does once slip is detected): then a frame's creep is
        # what is still missing, else it is the whole crab angle.
        self.odometry_crab = True
        self.reset()

    @property
    def target_offset_m(self) -> float:
        """Wanted lateral edge position relative to the vehicle centreline, + left, metres."""
        return self.v.cutter_left_m + self.v.cutter_width_m / 2.0 - self.overlap_m

    def reset(self, line: EdgeLine | None = None) -> None:
        """Forget the edge (new run); optionally seed it with the planned edge line."""
        self.line = line
        self._outliers: list[EdgeLine] = []
        self.relocks = getattr(self, "relocks", 0)
        self.distrusts = getattr(self, "distrusts", 0)
        self.prior_rejected = getattr(self, "prior_rejected", 0)
        self.prior_overrides = getattr(self, "prior_overrides", 0)
        self.prior_off = False  # the map's prior was overruled by a steady line this run
        self.distrust_until_t = -math.inf
        self.first_t: float | None = None
        self.integral_deg = 0.0
        self.prior_bias_m = 0.0
        self.last_seen_t: float | None = None
        self.rejected = 0
        self._last_pose: Pose2D | None = None
        self._crab_pose: Pose2D | None = None
        self._tracked_m = 0.0  # distance followed on the current line since it was (re)locked
        # The current line was locked although it lies farther than the plan gate from the
        # planned edge, because it was seen steadily: then the frame is off, not the line.
        self.off_plan = False
        # A run's first edge on probation (`first_lock_travel_m`): the frames since the latest
        # that agree with each other, as (line, odometry pose at the frame).
        self._first_cands: list[tuple[EdgeLine, Pose2D]] = []
        self.first_pending = getattr(self, "first_pending", 0)
        # The current line is the run's first lock and was taken near the bar's target (where
        # the turn, placed from the measured end line, put the bar on the ground), and has been
        # held since (no re-lock, restart or distrust): the run's edge, whatever the plan says.
        self.on_target = False

    def distrust(self, line: EdgeLine, t_s: float) -> None:
        """Replace the edge by ``line`` (e.g. the planned one) and refuse re-locking for
        ``distrust_s``: the edge followed so far was judged wrong."""
        self.line = line
        self._outliers.clear()
        self.last_seen_t = t_s
        self.distrust_until_t = t_s + self.c.distrust_s
        self.distrusts += 1
        self.on_target = False
        self._tracked_m = -math.inf  # a planned line teaches nothing about the crab angle

    def _near(self, line: EdgeLine, pose: Pose2D, plan: EdgeLine | None, gate_m: float) -> bool:
        """Whether ``line`` lies within ``gate_m`` of ``plan`` at the bar (True without a plan)."""
        if plan is None:
            return True
        xb = self.v.cutter_forward_m
        (y1, a1), (y2, a2) = (line_in_vehicle(ln, pose) for ln in (line, plan))
        return abs(y1 + xb * math.tan(a1) - y2 - xb * math.tan(a2)) <= gate_m

    def fuses(self, meas: EdgeLine, pose: Pose2D) -> bool:
        """Whether ``meas`` lies within the outlier gates (``max_jump_m`` at the bar,
        ``max_angle_change_deg``) of the held line, i.e. would be fused into it."""
        if self.line is None:
            return False
        xb = self.v.cutter_forward_m
        (y_f, a_f), (y_m, a_m) = (line_in_vehicle(ln, pose) for ln in (self.line, meas))
        return (abs(y_m + xb * math.tan(a_m) - y_f - xb * math.tan(a_f)) <= self.c.max_jump_m
                and abs(math.degrees(_wrap(a_m - a_f))) <= self.c.max_angle_change_deg)

    def _persistent(self, pose: Pose2D) -> bool:
        """Whether the last ``2 * relock_frames`` rejected lines agree within ``relock_spread_m``:
        an edge seen steadily that far from the plan is the plan's error (the frame is off after a
        turn under slip), not straw or a far field's edge (those jump about)."""
        n = 2 * self.c.relock_frames
        if len(self._outliers) < n:
            return False
        lat = [line_in_vehicle(m, pose)[0] for m in self._outliers[-n:]]
        return max(lat) - min(lat) < self.c.relock_spread_m

    def measure(self, pose: Pose2D, offset_m: float | None, angle_deg: float | None, t_s: float,
                prior: EdgeLine | None = None, prior_gate_m: float = 0.25,
                plan: EdgeLine | None = None, plan_gate_m: float = 0.6) -> bool:
        """Fuse one vision measurement taken at odometry ``pose``; returns whether it was used
        (`_measure_frame`; the parameters are its)."""
        before = self.rejected
        used = self._measure_frame(pose, offset_m, angle_deg, t_s, prior, prior_gate_m, plan, plan_gate_m)
        if self.line is None and self.rejected > before:
            # A frame rejected while a first line is on probation shows something else: the
            # frames are no longer one line over travel (a single frame on a patch's border,
            # then lines at 14 deg or 1-2 m off, must not be confirmed by a later frame that
            # happens to meet its extension: 15:30, seed 25, run 4).
            self._first_cands.clear()
        return used

    def _measure_frame(self, pose: Pose2D, offset_m: float | None, angle_deg: float | None, t_s: float,
                       prior: EdgeLine | None = None, prior_gate_m: float = 0.25,
                       plan: EdgeLine | None = None, plan_gate_m: float = 0.6) -> bool:
        """Fuse one vision measurement taken at odometry ``pose``; returns whether it was used.

        ``prior``: where the edge should be (e.g. the navigator's cut map, odometry frame); a
        measurement farther than ``prior_gate_m`` from it at the bar is rejected outright.
        ``plan``: where the run's edge is planned (odometry frame, kept on the field by the
        navigator): a new line -- a re-lock, a late first lock, a restart after the edge was
        lost -- must lie within ``plan_gate_m`` of it (the gap's far crop, a neighbouring
        field or an earlier lap's line are metres off); the fused updates of a held line are
        not gated by it.
        """
        if offset_m is None or angle_deg is None or not math.isfinite(offset_m):
            return False
        if abs(angle_deg) > self.c.max_angle_deg:
            self.rejected += 1
            return False
        meas = edge_to_odom(pose, offset_m, angle_deg, self.camera_forward_m, self.camera_left_m)
        steady = False  # seen steadily against the map's gate (below)
        if prior is not None and not self.prior_off:
            xb = self.v.cutter_forward_m
            y_p, a_p = line_in_vehicle(prior, pose)
            y_m, a_m = line_in_vehicle(meas, pose)
            diff = (y_m + xb * math.tan(a_m)) - (y_p + xb * math.tan(a_p))
            first = (self.line is None and self.c.first_lock_over_prior
                     and abs(y_m + xb * math.tan(a_m) - self.target_offset_m) <= self.c.max_initial_offset_m
                     and abs(math.degrees(a_m)) <= self.c.max_initial_angle_deg)
            if first and abs(diff - self.prior_bias_m) > prior_gate_m:
                # The run's first edge lies where the turn meant to put the bar, and the map
                # disagrees: the turn moved the odometry frame (and the map in it) off under
                # slip. Following the map's edge instead swung the vehicle 17 deg off an edge
                # seen on target at the stop (5 % slip, seed 2: run 12 at 53-70 cm). Taken when
                # relock_frames such frames agree (a single frame after the turn can be the
                # corner's); then the map gates nothing more this run.
                self._outliers.append(meas)
                n = self.c.relock_frames
                lat = [line_in_vehicle(m, pose)[0] for m in self._outliers[-n:]]
                near = all(abs(line_in_vehicle(m, pose)[0] + xb * math.tan(line_in_vehicle(m, pose)[1])
                               - self.target_offset_m) <= self.c.max_initial_offset_m for m in self._outliers[-n:])
                if len(lat) < n or max(lat) - min(lat) >= self.c.relock_spread_m or not near:
                    self.rejected += 1
                    self.prior_rejected += 1
                    return False
                self.prior_off = True
                self.prior_overrides += 1
            elif abs(diff - self.prior_bias_m) > prior_gate_m:
                # Straw, the gap's weeds or an earlier lap's line, not the edge the map knows --
                # unless it is seen steadily: the map lives in the odometry frame, and a turn
                # under slip can leave that frame 0.3-0.5 m off sideways; the map then gated the
                # real edge out for the whole run while the follower drove the map's (wrong)
                # edge (5 % slip, seed 3: two runs 36 / 45 cm beside their line, no edge held).
                # Straw and far fields jump about; a line that holds on 2 * relock_frames frames
                # is the edge.
                # Only while no line is held fresh: next to a held edge the map agrees with, a
                # second steady line is straw (a windrow beside the edge).
                persistent = False
                fresh = (self.line is not None and self.last_seen_t is not None
                         and t_s - self.last_seen_t <= self.c.hold_s)
                if self.c.relock_over_prior and t_s >= self.distrust_until_t and not fresh:
                    self._outliers.append(meas)
                    persistent = self._persistent(pose)
                if (not persistent and self.c.on_target_over_prior and self.on_target and fresh
                        and self.fuses(meas, pose)):
                    # The run's first line, taken where the turn put the bar and held since: the
                    # map, drawn in the odometry frame, is what is off (the last run's along error
                    # is sideways after the turn). Its gate took the line's first frame (no map
                    # edge yet at a run's start) and refused the rest; once the line went stale
                    # the follower steered 12 deg onto the map's edge 0.4 m beside it (truth,
                    # 10 % slip, seed 3, run 17: 46 cm).
                    persistent = True
                if not persistent:
                    self.rejected += 1
                    self.prior_rejected += 1
                    return False
                # The map is off for this run: no more gating by it (re-locking and the
                # follower's own jump gate guard the line from here on).
                self.prior_off = True
                self.prior_overrides += 1
                steady = True
            else:
                # The map drifts slowly with odometry: follow its offset from vision (a jump is
                # what the gate is for).
                self.prior_bias_m += 0.1 * (diff - self.prior_bias_m)
        if self.line is None:
            # First sight of the edge in a run: the turn put the bar near its target, so an
            # edge far from it or at a large angle is something else (a corner, a heap) --
            # unless nothing better has come for a while (then the turn was off).
            y_m, a_m = line_in_vehicle(meas, pose)
            yb = y_m + self.v.cutter_forward_m * math.tan(a_m)
            if self.first_t is None:
                self.first_t = t_s
            patient = t_s - self.first_t > self.c.hold_s
            near_target = abs(yb - self.target_offset_m) <= self.c.max_initial_offset_m
            if abs(math.degrees(a_m)) > self.c.max_initial_angle_deg:
                self.rejected += 1
                return False
            relock = False
            if not near_target and not (patient and self._near(meas, pose, plan, plan_gate_m)):
                self._outliers.append(meas)
                if not ((patient or steady) and self._persistent(pose)):
                    self.rejected += 1
                    return False
                relock = True
            if self.c.first_lock_travel_m > 0.0 and self._on_probation(meas, pose, plan):
                held = self._steady_first(meas, pose)
                if held is None:
                    self.first_pending += 1
                    return False
                meas = held
            if relock:
                self.relocks += 1
            self._outliers.clear()
            self.off_plan = not near_target and not self._near(meas, pose, plan, plan_gate_m)
            self.on_target = near_target
            self.line = meas
            self.last_seen_t = t_s
            self._tracked_m = 0.0
            return True
        # Compare in the vehicle frame at the bar, where the error matters.
        y_f, a_f = line_in_vehicle(self.line, pose)
        y_m, a_m = line_in_vehicle(meas, pose)
        xb = self.v.cutter_forward_m
        yb_f = y_f + xb * math.tan(a_f)
        yb_m = y_m + xb * math.tan(a_m)
        stale = (self.last_seen_t is None or t_s - self.last_seen_t > self.c.hold_s) and \
            t_s >= self.distrust_until_t
        if not stale and (abs(yb_m - yb_f) > self.c.max_jump_m
                          or abs(math.degrees(_wrap(a_m - a_f))) > self.c.max_angle_change_deg):
            self.rejected += 1
            # Outliers that agree with each other frame after frame are the real edge (the
            # filtered line was wrong): re-lock on them.
            self._outliers.append(meas)
            if len(self._outliers) >= self.c.relock_frames and t_s >= self.distrust_until_t:
                lat = [line_in_vehicle(m, pose)[0] for m in self._outliers[-self.c.relock_frames:]]
                near = self._near(meas, pose, plan, plan_gate_m)
                if max(lat) - min(lat) < self.c.relock_spread_m and (near or self._persistent(pose)):
                    self.off_plan = not near
                    self.on_target = False
                    self.line = self._outliers[-1]
                    self._outliers.clear()
                    self.last_seen_t = t_s
                    self.relocks += 1
                    self._tracked_m = 0.0
                    return True
            return False
        if (stale and self.c.restart_max_angle_deg > 0
                and abs(math.degrees(a_m)) > self.c.restart_max_angle_deg):
            # A restart after the held line went stale takes a single frame, so it is held to the
            # first lock's angle: the run's edge is near parallel to the heading, a line at 11-16
            # deg to it (the corner's bend, straw, the vehicle's shadow at the lap-start runs) was
            # taken and followed out of the crop (vision, 10 % slip: runs 4 and 12, 0.3-0.5 m).
            self.rejected += 1
            return False
        far = stale and not self._near(meas, pose, plan, plan_gate_m)
        if far:
            # The held line is old and this one lies far from the plan: straw or a far field's
            # edge jumps about, but a line seen steadily is the edge (the frame is off after a
            # turn under slip), as for a first lock; without this the follower stayed on the
            # wrong planned edge for the rest of the run (10 % slip, seed 1: 0.7 m beside it).
            self._outliers.append(meas)
            if not self._persistent(pose):
                self.rejected += 1
                return False
            self.relocks += 1
        self._outliers.clear()
        if stale:
            # The held line is old: start again from this measurement.
            self.off_plan = far
            self.on_target = False
            self.line = meas
            self.last_seen_t = t_s
            self._tracked_m = 0.0
            return True
        if self._tracked_m == -math.inf and self.c.retrack_after_distrust and t_s >= self.distrust_until_t:
            # Vision's frames are fused into the planned line `distrust` put in again: from here
            # the line is vision's, so it is tracked again (`_tracked_m` gates the frame's lateral
            # localisation and the crab angle). Left at -inf, one rejected no-crop cue early in a
            # run kept the frame from the edge for the rest of it: 15:30, seed 25, lap 1 south,
            # a cue at 1.8 m, then the phone gyroscope's heading drifted 5.4 deg over 18 m with the
            # edge followed on target, the frame 1.0 m off sideways at the run's end, and the
            # runs from the next corners started on a planned edge 0.5-1.2 m off.
            self._tracked_m = 0.0
        self._learn_crab(pose, yb_m - yb_f)
        # The edge's direction changes slowly and single-frame angles are noisy (a few degrees
        # are many centimetres at the look-ahead): filter the angle much harder than the offset.
        yb = yb_f + self.c.filter_alpha * (yb_m - yb_f)
        a = a_f + self.c.angle_alpha * _wrap(a_m - a_f)
        # Back to the odometry frame: the point at the bar, with the fused angle.
        c, s = math.cos(pose.heading_rad), math.sin(pose.heading_rad)
        self.line = EdgeLine(pose.x_m + c * xb - s * yb, pose.y_m + s * xb + c * yb,
                             _wrap(pose.heading_rad + a))
        self.last_seen_t = t_s
        return True

    def _on_probation(self, meas: EdgeLine, pose: Pose2D, plan: EdgeLine | None) -> bool:
        """Whether a run's first line must prove itself over travel (`_steady_first`): every one
        with ``first_lock_parallel_deg`` 0; else one at more than that to the planned edge's
        direction (the heading's without a plan), or any while a probation runs. The run's edge
        is parallel to the run; a patch's border met after the turn was locked at +7..+12 deg
        (seed 33, larger corner patches), and locking every first line late cost the runs where
        the frame was off (the bar drifted on the plan and the over-read edge never agreed)."""
        lim = self.c.first_lock_parallel_deg
        if lim <= 0.0 or self._first_cands:
            return True
        ref = plan.angle_rad if plan is not None else pose.heading_rad
        return abs(math.degrees(_wrap(meas.angle_rad - ref))) > lim

    def _steady_first(self, meas: EdgeLine, pose: Pose2D) -> EdgeLine | None:
        """Probation of a run's first edge over travel (`first_lock_travel_m`).

        The run's edge is one straight line on the ground: in the odometry frame it stays put
        while the vehicle moves, so every frame's line points at the same place at the bar
        and in the same direction. A corner patch's border (weeds, unripe plants), met right
        after a turn, is a curve: each frame sees its tangent where the camera passes, and
        the lines bend as the vehicle goes by -- each frame's step stays under the held line's
        angle gate, so a first lock on it was followed around the patch (16 x 15 m, seed 26:
        +7.7 deg, then -3 .. -11.5 deg within 1.5 m; the bar swung to -31 cm). Here the frames
        kept are those since the latest that agree with each other (at the bar of ``pose``
        within ``relock_spread_m``, directions within ``first_lock_spread_deg``; older ones
        are dropped until they do; a frame the first-lock gates reject clears them, `measure`);
        once at least ``relock_frames`` of them span ``first_lock_travel_m`` of travel, their
        mean line is returned, else None (the follower keeps the fallback, the planned edge).
        """
        cands = self._first_cands
        cands.append((meas, pose))
        xb = self.v.cutter_forward_m

        def at_bar(line: EdgeLine) -> float:
            y, a = line_in_vehicle(line, pose)
            return y + xb * math.tan(a)

        while True:
            ybs = [at_bar(m) for m, _ in cands]
            rel = [_wrap(m.angle_rad - meas.angle_rad) for m, _ in cands]
            if len(cands) == 1 or (max(ybs) - min(ybs) <= self.c.relock_spread_m
                                   and math.degrees(max(rel) - min(rel)) <= self.c.first_lock_spread_deg):
                break
            cands.pop(0)
        p0 = cands[0][1]
        if (len(cands) < self.c.relock_frames
                or math.hypot(pose.x_m - p0.x_m, pose.y_m - p0.y_m) < self.c.first_lock_travel_m):
            return None
        yb = sum(ybs) / len(ybs)
        a = _wrap(meas.angle_rad + sum(rel) / len(rel) - pose.heading_rad)
        cands.clear()
        c, s = math.cos(pose.heading_rad), math.sin(pose.heading_rad)
        # the mean line, through its point at the bar, in the odometry frame
        return EdgeLine(pose.x_m + c * xb - s * yb, pose.y_m + s * xb + c * yb, _wrap(pose.heading_rad + a))

    def _learn_crab(self, pose: Pose2D, innovation_m: float) -> None:
        """Side slip moves the vehicle sideways where dead reckoning does not see it, so a
        straight edge held in the odometry frame creeps across it: each fused frame's
        innovation at the bar per metre driven measures the crab angle still missing. Only
        positions are used (a bias in the edge angle would bias the crab angle)."""
        last, self._crab_pose = self._crab_pose, pose
        if last is None or self.c.crab_gain <= 0.0 or self._tracked_m < self.c.crab_settle_m:
            return
        c, s = math.cos(pose.heading_rad), math.sin(pose.heading_rad)
        ds = c * (pose.x_m - last.x_m) + s * (pose.y_m - last.y_m)
        if ds < 0.03 or abs(innovation_m) > self.c.crab_band_m:
            return
        # A first-order filter (gain alpha) tracking a ramp lags by (1 - alpha)/alpha steps:
        # the innovation is the creep of one step divided by alpha. Edge further right than
        # held (innovation < 0) = the vehicle drifts left more than assumed (crab + left).
        missing = -self.c.filter_alpha * innovation_m / ds
        blim = math.radians(self.c.crab_max_deg)
        step = math.atan(missing) if self.odometry_crab else math.atan(missing) - self.crab_rad
        self.crab_rad = max(-blim, min(blim, self.crab_rad + self.c.crab_gain * step))

    def lateral_error_m(self, pose: Pose2D) -> float | None:
        """Estimated edge position at the bar minus its target, + = edge too far left."""
        if self.line is None:
            return None
        y, a = line_in_vehicle(self.line, pose)
        return y + self.v.cutter_forward_m * math.tan(a) - self.target_offset_m

    def _pursuit(self, line: EdgeLine, pose: Pose2D) -> float:
        """Pure pursuit (deg) of the rear-axle path parallel to ``line`` that puts the bar's
        target point on it, taking the crab angle into account: the vehicle travels at
        ``crab_rad`` to its heading, so it must head that much off the edge, and the bar,
        ``cutter_forward_m`` ahead, then sits ``cutter_forward_m * tan(crab)`` to the side."""
        y, a = line_in_vehicle(line, pose)
        ld = self.c.lookahead_m
        b = self.crab_rad if self.c.crab_pursuit and self.crab_active else 0.0
        path = (self.target_offset_m - self.v.cutter_forward_m * math.tan(b)) / max(math.cos(a), 0.3)
        # The offset part is limited so that the vehicle approaches a far line at no more than
        # ``max_approach_deg`` to it: a 0.7 m offset (a re-acquired edge after a turn under slip)
        # otherwise swung the heading 25-30 deg onto the line, past vision's angle gates, and
        # the edge was lost in the overshoot. Offsets below ld * tan(max_approach) are unchanged.
        lim = ld * math.tan(math.radians(self.c.max_approach_deg)) if self.c.max_approach_deg > 0 else math.inf
        y_l = max(-lim, min(lim, y - path)) + ld * math.tan(a - b)
        curv = 2.0 * y_l / (ld * ld + y_l * y_l)
        return math.degrees(math.atan(self.v.wheelbase_m * curv))

    def steer(self, pose: Pose2D, dt: float, t_s: float, fallback: EdgeLine | None = None) -> float | None:
        """Steering angle (deg, + left), or None when there is no usable edge.

        ``fallback``: an edge line (odometry frame) to follow when vision has none, e.g. the
        planned one; then the integral term and the crab angle are left alone.
        """
        ds = 0.0
        if self._last_pose is not None:
            c, s = math.cos(pose.heading_rad), math.sin(pose.heading_rad)
            ds = c * (pose.x_m - self._last_pose.x_m) + s * (pose.y_m - self._last_pose.y_m)
        self._last_pose = pose
        line = self.line
        if line is not None and self.last_seen_t is not None and t_s - self.last_seen_t > self.c.hold_s:
            line = None
        if line is None:
            # No fresh edge: follow the caller's fallback (the planned edge, dead reckoning).
            if fallback is None:
                return None
            return self._pursuit(fallback, pose)
        delta = self._pursuit(line, pose)
        err = self.lateral_error_m(pose) or 0.0
        # Integrate only near the target: the integral is for steady side slip, not for the
        # transient after a turn (it would wind up and overshoot).
        if abs(err) < self.c.i_band_m:
            self.integral_deg += self.c.k_i_deg_per_m_s * err * dt
        lim = self.c.i_limit_deg
        self.integral_deg = max(-lim, min(lim, self.integral_deg))
        if ds > 0.0:
            self._tracked_m += ds
        return delta + self.integral_deg


class CentroidController:
    """The paper's controller: steer to keep the crop centroid at the image centre.

    ``steering_error`` is the centroid's horizontal position (-1 left .. +1 right); a crop
    centroid right of the set point steers right.
    """

    def __init__(self, config: CentroidConfig) -> None:
        self.c = config
        self.reset()

    def reset(self) -> None:
        self.filtered: float | None = None

    def measure(self, steering_error: float | None, crop_seen: bool) -> None:
        if not crop_seen or steering_error is None:
            return
        e = float(steering_error)
        self.filtered = e if self.filtered is None else self.filtered + self.c.filter_alpha * (e - self.filtered)

    def steer(self) -> float | None:
        if self.filtered is None:
            return None
        return -self.c.k_deg * (self.filtered - self.c.setpoint)


def edge_view_problem(vehicle: VehicleParams, camera_left_m: float, overlap_m: float,
                      limit_m: float = 0.05) -> str | None:
    """Why vision cannot measure the cut edge on this mount, or None.

    The edge follower holds the cut/uncut edge where the bar's left end less ``overlap_m`` runs.
    Right of the camera's foot line (the packaged mount: under it) the camera sees the stand's
    side face down to its foot, which is the edge. Left of it the camera stands over the crop and
    looks down on its top: a ray-cast 0.95-1.1 m stand 0.10-0.15 m left of the foot reads 3-8 deg
    off (no edge at all beyond that), and a run's turn takes that angle for the frame's heading.
    Closed loop, 1.5 m bar on the default mount (edge 0.15 m left): 99.06 % harvested, 6.3 cm RMS,
    turns' heading offset at its 6 deg clamp; the camera moved 0.15 m left, over the edge: 99.88 %,
    2.2 cm (docs/navigation.md). Moving the bar instead is not advised: one run, 85.7 %.

    Parameters
    ----------
    vehicle : VehicleParams
        Cutter bar geometry (``cutter_left_m``, ``cutter_width_m``), metres.
    camera_left_m : float
        Camera mount left of the centreline, metres.
    overlap_m : float
        The bar's overlap beyond the edge (nav config ``drive.overlap_m``), metres.
    limit_m : float
        How far left of the foot line the edge may run (0.05 m: its angle stays within 0.5 deg).

    Returns
    -------
    str or None
        One line saying where the edge runs and how to mount the camera, None when it is fine.
    """
    edge = vehicle.cutter_left_m + vehicle.cutter_width_m / 2.0 - overlap_m - camera_left_m
    if edge <= limit_m:
        return None
    return (f"the cut edge (bar's left end less the {overlap_m:g} m overlap) runs {edge:.2f} m left of the "
            f"camera's foot line: the camera looks down on the standing crop and vision reads its top, not "
            f"its foot (edge angle off by degrees); mount the camera over the edge (camera left_m = "
            f"{camera_left_m + edge:.2f} m)")
