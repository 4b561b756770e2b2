"""The navigator: an explicit state machine that turns observations into drive commands.

States and the events that move between them are ONE table, `TRANSITIONS`; anything not in
the table is ignored. The same navigator drives the simulator and the real robot: it sees
only vision observations (duck-typed `wheatnav.vision.CropObservation`), the actuator's
state and odometry (`wheatnav.interfaces`) and, optionally, a GPS position in field metres.

Localisation is modest: odometry dead reckoning in the field frame from the planned start
pose (in ground metres by the learnt wheel-slip scale), kept on the field by what vision sees
(`[localise]`: the tracked edge is the run's planned edge, sideways and in direction; a
cue-ended run's bar is just past the planned end line). Lateral control comes from vision
(the cut/uncut edge); the field end comes from vision (the paper's cue), gated by the planned
run length; GPS, ~5 m on a phone, only serves the geofence.
"""

from __future__ import annotations

import enum
import math
from collections import deque
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from shapely.geometry import Point

from wheatnav.camera.model import CameraModel, Pose2D
from wheatnav.interfaces import STOP, ActuatorState, DriveCommand, Odometry, YawRate
from wheatnav.nav.config import NavConfig
from wheatnav.nav.control import (
    CentroidController,
    EdgeFollower,
    EdgeLine,
    edge_to_odom,
    line_in_vehicle,
)
from wheatnav.nav.cutmap import CutMap
from wheatnav.nav.eof import CueTrack, EndOfFieldDetector, bar_front_forward_m, bar_front_signal
from wheatnav.nav.planner import Manoeuvre, RectSpiralPlanner, Segment
from wheatnav.sim.vehicle import VehicleParams, arc_step, cutter_segment


class NavState(enum.Enum):
    START = "start"  # waiting for the actuator and the first crop
    FOLLOW = "follow"  # straight run along the cut/uncut edge
    END_OF_FIELD = "end_of_field"  # field end seen: finishing the run
    TURN_RIGHT = "turn_right"  # manoeuvre into the next run
    DONE = "done"  # no standing crop left
    STOPPED = "stopped"  # fault: motors stopped, cutter off


class Event(enum.Enum):
    READY = "ready"
    END_DETECTED = "end_detected"
    RUN_FINISHED = "run_finished"
    FIELD_FINISHED = "field_finished"
    TURN_DONE = "turn_done"
    NO_CROP = "no_crop"
    ACTUATOR_FAULT = "actuator_fault"
    GEOFENCE = "geofence"
    NO_GPS = "no_gps"
    STOP_REQUEST = "stop_request"
    CAMERA_FAULT = "camera_fault"  # no new frame for camera_timeout_s, or a frozen (repeated) frame


_FAULTS = (Event.ACTUATOR_FAULT, Event.GEOFENCE, Event.NO_GPS, Event.STOP_REQUEST, Event.CAMERA_FAULT)
S, E = NavState, Event
TRANSITIONS: dict[tuple[NavState, Event], NavState] = {
    (S.START, E.READY): S.FOLLOW,
    (S.FOLLOW, E.END_DETECTED): S.END_OF_FIELD,
    (S.FOLLOW, E.FIELD_FINISHED): S.DONE,
    (S.FOLLOW, E.NO_CROP): S.STOPPED,
    (S.END_OF_FIELD, E.RUN_FINISHED): S.TURN_RIGHT,
    (S.END_OF_FIELD, E.FIELD_FINISHED): S.DONE,
    (S.TURN_RIGHT, E.TURN_DONE): S.FOLLOW,
    **{(st, ev): S.STOPPED for st in (S.START, S.FOLLOW, S.END_OF_FIELD, S.TURN_RIGHT) for ev in _FAULTS},
}
del S, E


@dataclass
class _TurnExec:
    manoeuvre: Manoeuvre
    index: int = 0
    phase: str = "steer"  # steer -> drive
    start_odo_m: float = 0.0
    phase_t_s: float = 0.0
    start_heading_rad: float = 0.0  # odometry heading when the segment's drive began
    segs: list[Segment] = field(default_factory=list)
    aligns: int = 0  # vision-closed heading corrections done
    wait_t_s: float | None = None  # segments done at this time: waiting for fresh frames
    angles: list[float] = field(default_factory=list)  # new run's edge angles seen since the stop
    offsets: list[float] = field(default_factory=list)  # ... and the bar's lateral errors (m, + = edge left)
    shifts: int = 0  # sideways re-placements done
    refused: int = 0  # re-placements not driven (footprint would leave field + gap)
    final: tuple[float, float] | None = None  # last agreeing (edge angle deg, bar error m)


@dataclass
class NavLog:
    """What happened: transitions and end-of-field events (JSON-ready dicts)."""

    transitions: list[dict[str, Any]] = field(default_factory=list)
    eof_events: list[dict[str, Any]] = field(default_factory=list)
    rejected_eof: list[dict[str, Any]] = field(default_factory=list)
    deferred_eof: list[dict[str, Any]] = field(default_factory=list)  # straight-ahead cues the bar's corridor did not second
    turns: list[dict[str, Any]] = field(default_factory=list)


class Navigator:
    """Coverage navigation: FOLLOW -> END_OF_FIELD -> TURN_RIGHT -> FOLLOW ... -> DONE.

    Parameters
    ----------
    planner : RectSpiralPlanner
        Gives the runs, the start pose and the turns.
    vehicle : VehicleParams
        Geometry and limits of the platform.
    config : NavConfig
    camera : CameraModel
        The camera (mount relative to the rear axle, intrinsics at the frames' size).
    """

    def __init__(self, planner: RectSpiralPlanner, vehicle: VehicleParams, config: NavConfig,
                 camera: CameraModel) -> None:
        self.planner = planner
        self.vehicle = vehicle
        self.config = config
        self.runs = planner.runs()
        if not self.runs:
            raise ValueError("planner has no runs: the field is empty")
        self.state = NavState.START
        self.pose = planner.start_pose()
        self.odo_m = 0.0
        self.run_index = 0
        self.run_start_odo_m = 0.0
        self.log = NavLog()
        self.eof = EndOfFieldDetector(config.eof)
        self.camera = camera
        # The run's own overlap: the planner gives first-lap runs more when it spreads a remainder.
        self.edge = EdgeFollower(vehicle, config.edge, self.runs[0].overlap_m, camera.forward_m, camera.left_m)
        # The end-of-field cue is read straight ahead of the bar, well inside the crop.
        self._cue_band = self._cue_band_for(self.runs[0])
        self.eof.expected_distance_m = self._expected_front_m(0.5 * (self._cue_band[0] + self._cue_band[1]))
        self.eof.reset()
        # Second opinion: vision's own straight-ahead cue (crop_distance_m, camera's centre line).
        self.eof_ahead = EndOfFieldDetector(config.eof, self._expected_front_m(camera.left_m))
        # Third opinion: vision's own single-frame end cue (the cut/uncut edge ends right ahead).
        self.eof_flag = CueTrack()
        self.centroid = CentroidController(config.centroid)
        h = min(config.edge.crop_height_m, 0.9 * camera.height_m)
        self._top_view_factor = camera.height_m / (camera.height_m - h) if h > 0 else 1.0
        hf = min(max(config.edge.top_view_far_height_m, h), 0.9 * camera.height_m) if h > 0 else 0.0
        self._top_view_far_factor = camera.height_m / (camera.height_m - hf) if hf > 0 else 1.0
        self._mask_camera: CameraModel | None = None  # the camera at the vision mask's size
        self.stop_reason = ""
        self._t: float | None = None
        self._history: deque[tuple[float, Pose2D]] = deque(maxlen=200)
        self._last_crop_t: float | None = None
        self._run_t0: float = 0.0
        self._not_ready_since: float | None = None
        self._last_gps_t: float | None = None
        self._start_t: float | None = None
        # Camera health: last frame time, since when frames are wanted, the last frame's digest and
        # how many frames in a row carried it.
        self._last_frame_t: float | None = None
        self._frames_wanted_since: float | None = None
        self._digest: int | None = None
        self._same_frames = 0
        self._left_start = False
        self._eof_odo_m = 0.0
        self._eof_offset_m = config.eof.fire_offset_m  # how far the bar was past the end line at the event
        self._frame_step_m: float | None = None  # distance driven between frames while following
        self._frame_odo_m: float | None = None
        self._turn: _TurnExec | None = None
        self._last_cmd = DriveCommand(0.0, 0.0, cutter_on=False)
        self.steer_deg = 0.0
        self._odo_steer: float | None = None
        self._fence = planner.allowed.buffer(config.safety.geofence_margin_m)
        self._outside_fixes = 0
        self.odo_scale = 1.0
        self._odo_ratios: list[float] = []
        self.last_cue: tuple[float | None, float | None] = (None, None)
        # The navigator's own map of what it has cut (odometry frame): the prior for the run's
        # end line and edge, weighed by how well it has agreed with vision's field ends.
        mc = config.map
        self.cutmap = (CutMap((0.0, 0.0, planner.length_m, planner.width_m), margin_m=planner.gap_m + 1.0,
                              cell_m=mc.cell_m) if mc.enabled else None)
        self._map_end_m: float | None = None  # travelled (odometry m) with the bar at the end line
        self._patch_line_m: float | None = None  # a patch's cue deferred: the run goes on to here
        self._patch_held = False  # ... because the cue held from before the window (eof.held_line_to_window)
        self._end_far_confirmed = False  # the last end's line: the crop beyond stood where the plan puts it
        self._held_clear = 0  # frames in a row with crop in the corridor since then
        self._map_resid: list[float] = []  # cue minus map at each end fired by the cue, metres
        self._map_edge: EdgeLine | None = None
        self._eof_source = "vision"
        self._eof_expected_m = 0.0
        self._lat_diffs: list[float] = []  # |vision edge - map edge| at the bar, this run
        self._lat_stat: list[float] = []  # their median per finished run
        # Odometry frame -> the frame the cut map was drawn in (rotation rad, translation m):
        # re-anchoring the pose on a seen edge moves the odometry frame, not the map.
        self._map_T = (0.0, 0.0, 0.0)
        self._loc_lat: list[float] = []  # sideways corrections of the frame (edge - plan at the bar, m)
        self._loc_along: list[float] = []  # along-track ones at cue-ended runs (m, + = odometry short)
        # The phone gyroscope ([gyro]): latest sample and when it came, the learnt bias (deg/s),
        # standing seconds it was learnt from, the wheel speed at the previous tick.
        self._yaw: YawRate | None = None  # the sample that came this tick (None: none new)
        self._yaw_prev_t: float | None = None  # the previous sample's own time stamp
        self._yaw_t: float | None = None  # the navigator's time when the last sample came
        self.gyro_bias_dps = 0.0
        self._still_s = 0.0
        self._prev_speed: float | None = None

    def _expected_front_m(self, lat: float) -> float | None:
        """Camera -> crop front distance inside the field at lateral ``lat``: the crop stands right
        at the bar, or the image bottom hides its foot (then the bottom row's distance is seen)."""
        cam = self.camera
        _, col = cam.ground_to_pixel(np.array([cam.forward_m + 1.5]), np.array([lat]))
        col = float(np.clip(col[0], 0, cam.width - 1)) if np.isfinite(col[0]) else (cam.width - 1) / 2
        gx, gy = cam.pixel_to_ground(np.array([cam.height - 1.0]), np.array([col]))
        bar = math.hypot(self.vehicle.cutter_forward_m - cam.forward_m, lat - cam.left_m)
        d_bottom = float(np.hypot(gx[0] - cam.forward_m, gy[0] - cam.left_m))
        if not math.isfinite(d_bottom):
            return None
        return max(bar, d_bottom)

    # ------------------------------------------------------------------ state machine
    def fire(self, event: Event, t_s: float, **info: Any) -> bool:
        """Apply an event through `TRANSITIONS`; returns whether the state changed."""
        new = TRANSITIONS.get((self.state, event))
        if new is None:
            return False
        self.log.transitions.append({"t_s": round(t_s, 3), "from": self.state.value, "event": event.value,
                                     "to": new.value, "run": self.run_index, **info})
        if new is NavState.STOPPED:
            self.stop_reason = event.value
        self.state = new
        return True

    def request_stop(self, t_s: float) -> None:
        """Operator stop: STOPPED from any active state."""
        self.fire(Event.STOP_REQUEST, t_s)

    @property
    def run(self):
        return self.runs[self.run_index]

    @property
    def travelled_m(self) -> float:
        """Distance driven since the current run started, metres (odometry)."""
        return self.odo_m - self.run_start_odo_m

    def expected_run_m(self) -> float:
        """Expected distance from the run's start to its end line (bar travel), odometry
        metres: from the cut map while it is trusted (`map_trusted`) and its line lies within
        the plan's own odometry window of the plan's (``eof.plan_overrun_frac`` of the run +
        ``eof.plan_overrun_m``; with ``eof.map_end_near_plan``), else from the plan.

        A trusted map's line far from the plan's is some other cut in the corridor (a turn's
        sweep, an overrun): taken, it ended a 13 m run by odometry after 6 m (5 % slip, seed 7)."""
        m = self._map_end_usable_m()
        return self.plan_run_m() if m is None else m

    def _map_end_usable_m(self) -> float | None:
        """The cut map's end line (distance driven) where `expected_run_m` takes it -- the map
        trusted, its line near the plan's (``eof.map_end_near_plan``) --, else None. The turn
        is placed from the same line: a map line refused for the run's end but taken for the
        turn planned it 11 m back, outside the field, after odometry had ended the run at the
        plan's line (no neighbour, seed 2: the next run 70 cm RMS)."""
        m = self._map_end_m
        if m is None or not self.map_trusted():
            return None
        e = self.config.eof
        plan = self.plan_run_m()
        if e.map_end_near_plan and abs(m - plan) > e.plan_overrun_frac * plan + e.plan_overrun_m:
            return None
        return m

    def plan_run_m(self) -> float:
        """Planned distance from the run's start to its end line (bar travel), in odometry
        metres (the wheels over-read by the learnt slip factor)."""
        r = self.run
        return (r.length_m + (self.config.turn.margin_m if r.index > 0 else 0.0)) * self.odo_scale

    # ------------------------------------------------------------------ cut map
    def map_agreement(self) -> tuple[float, float] | None:
        """(bias, spread) of vision's field ends minus the map's over the last runs ended by
        the cue (median and robust 1 sigma about it, metres); None before ``map.min_runs``
        such runs (or without a map).

        The map's error is odometry's, which builds up smoothly (wheel slip: a bias that
        grows with distance); the cue's error is new on every run (a spread about zero). So
        a small bias says the map holds, whatever the spread, and the spread says how much
        to believe a single cue.
        """
        if self.cutmap is None or len(self._map_resid) < self.config.map.min_runs:
            return None
        r = np.asarray(self._map_resid[-self.config.map.history_runs:])
        b = float(np.median(r))
        return b, float(1.4826 * np.median(np.abs(r - b)))

    def map_sigma_m(self) -> float | None:
        """The map's own uncertainty along the run (metres): its bias against vision, at least
        3 cm; None while unknown."""
        a = self.map_agreement()
        return None if a is None else max(0.03, abs(a[0]))

    def slip_detected(self) -> bool:
        """Whether this ground makes the vehicle slip: a learnt crab angle beyond
        ``edge.crab_detect_deg`` or an odometry scale beyond ``1 + eof.slip_deadband``. The
        slip measures (sideways re-placement, re-anchoring, crab feed-forward) act only then:
        without slip the turns and odometry are good, and the cut map is kept as it is."""
        return (abs(math.degrees(self.edge.crab_rad)) > self.config.edge.crab_detect_deg
                or self.odo_scale > 1.0 + self.config.eof.slip_deadband)

    def map_trusted(self) -> bool:
        """Whether the map has agreed with vision well enough to gate vision by it."""
        a = self.map_agreement()
        mc = self.config.map
        if not (mc.edge_prior and a is not None and abs(a[0]) <= mc.trust_sigma_m and a[1] <= mc.max_spread_m
                and self.config.steering.controller == "edge" and self._lat_stat):
            return False
        # ... and its edges lie where vision sees them (side slip drifts odometry sideways)
        lat = self._lat_stat[-mc.history_runs:]
        return float(np.median(lat)) <= mc.max_edge_diff_m and self._run_lat_ok()

    def _run_lat_ok(self) -> bool:
        d = self._lat_diffs
        return len(d) < 10 or float(np.median(d[-25:])) <= self.config.map.max_edge_diff_m

    def _update_map(self) -> None:
        """Refresh the map's end line and edge for the current run (on each new frame)."""
        if self.cutmap is None:
            return
        v = self.vehicle
        bar = cutter_segment(v, self._map_pose()).mean(axis=0)
        if self._map_end_m is None or self._map_end_m - self.travelled_m > 1.0:
            # Frozen in the last metre: there the bar's own cut is under the corridor.
            h = self.run.heading_rad + self._map_T[0]
            d = self.cutmap.end_ahead((float(bar[0]), float(bar[1])), h,
                                      0.3 * v.cutter_width_m, max_m=self.run.length_m + 6.0)
            if d is None or d < 0.3:
                # Nothing ahead by the map when the plan has a run: leave it to the plan (and
                # to vision's "no crop", which finishes the field).
                self._map_end_m = None
            else:
                x0, y0, x1, y1 = self.cutmap.field
                ex, ey = bar[0] + d * math.cos(h), bar[1] + d * math.sin(h)
                # An end on the field boundary is in true metres (the wheels over-read by the
                # learnt odo_scale); an end on an earlier cut is in odometry metres already.
                on_border = min(abs(ex - x0), abs(ex - x1), abs(ey - y0), abs(ey - y1)) < 0.06
                # (With localisation the map is in ground metres throughout.)
                ground = on_border or self.config.localise.enabled
                self._map_end_m = self.travelled_m + d * (self.odo_scale if ground else 1.0)
        self._map_edge = self._map_edge_line()

    def _map_pose(self) -> Pose2D:
        """The odometry pose in the cut map's frame."""
        phi, tx, ty = self._map_T
        p = self.pose
        c, s = math.cos(phi), math.sin(phi)
        return Pose2D(c * p.x_m - s * p.y_m + tx, s * p.x_m + c * p.y_m + ty, p.heading_rad + phi)

    def _move_odometry_frame(self, new: Pose2D) -> None:
        """Re-anchor: the pose becomes ``new`` (same place on the ground); the cut map keeps
        its frame, so the odometry -> map transform takes the inverse move."""
        old = self.pose
        phi, tx, ty = self._map_T
        phi2 = phi - (new.heading_rad - old.heading_rad)
        c1, s1 = math.cos(phi), math.sin(phi)
        c2, s2 = math.cos(phi2), math.sin(phi2)
        tx2 = tx + (c1 * old.x_m - s1 * old.y_m) - (c2 * new.x_m - s2 * new.y_m)
        ty2 = ty + (s1 * old.x_m + c1 * old.y_m) - (s2 * new.x_m + c2 * new.y_m)
        self._map_T = (phi2, tx2, ty2)
        self.pose = new

    # ------------------------------------------------------------------ localisation
    def _move_frame(self, dphi: float, centre: tuple[float, float], shift: tuple[float, float]) -> None:
        """Correct the odometry frame: rotate everything held in it by ``dphi`` (rad) about
        ``centre`` then translate by ``shift`` (metres) -- the pose, its history, the edge
        follower's lines -- so that steering on the held edge is unchanged. The cut map moves
        with the frame (it is drawn from the corrected pose from now on)."""
        c, sn = math.cos(dphi), math.sin(dphi)
        cx, cy = centre

        def pt(x: float, y: float) -> tuple[float, float]:
            dx, dy = x - cx, y - cy
            return cx + c * dx - sn * dy + shift[0], cy + sn * dx + c * dy + shift[1]

        def pose(p: Pose2D | None) -> Pose2D | None:
            return None if p is None else Pose2D(*pt(p.x_m, p.y_m), p.heading_rad + dphi)

        def line(ln: EdgeLine | None) -> EdgeLine | None:
            return None if ln is None else EdgeLine(*pt(ln.x_m, ln.y_m), ln.angle_rad + dphi)

        self.pose = pose(self.pose)
        self._history = deque(((t, pose(p)) for t, p in self._history), maxlen=self._history.maxlen)
        e = self.edge
        e.line = line(e.line)
        e._outliers = [line(ln) for ln in e._outliers]
        e._last_pose = pose(e._last_pose)
        e._crab_pose = pose(e._crab_pose)
        self._map_edge = line(self._map_edge)

    def _ground_scale(self) -> float:
        """Wheel metres per ground metre for the pose: 1 within ``localise.scale_deadband`` of it
        (without slip the cue's confirm frames make the scale read ~0.5 % high, and a pose shrunk
        by that would be 10 cm short after a 20 m run), the learnt odometry scale itself beyond
        twice the dead band, a linear ramp between. (Less the dead band throughout, a scale of
        1.043 dead-reckoned every 90 deg turn ~1 deg too far at 10 % slip.)"""
        x, db = self.odo_scale - 1.0, self.config.localise.scale_deadband
        if x <= db:
            return 1.0
        return 1.0 + (x if x >= 2.0 * db else 2.0 * (x - db))

    def _edge_in_field(self, pose: Pose2D, offset_m, angle_deg) -> bool:
        """Whether a vision edge abreast of the bar lies inside the field (grown by
        ``localise.field_margin_m``, the frame's own error): with the frame kept on the field,
        an edge beyond that is the gap's or the neighbouring field's, whose clean straight line
        would otherwise be re-locked on and followed out of the field. True when it cannot be
        judged (no edge, localisation off)."""
        lc = self.config.localise
        if (not lc.enabled or offset_m is None or angle_deg is None or not math.isfinite(offset_m)
                or not math.isfinite(angle_deg) or abs(angle_deg) > 80.0):
            return True
        y, a = line_in_vehicle(edge_to_odom(pose, offset_m, angle_deg, self.camera.forward_m,
                                            self.camera.left_m), pose)
        xb = self.vehicle.cutter_forward_m
        lat = y + xb * math.tan(a)
        c, sn = math.cos(pose.heading_rad), math.sin(pose.heading_rad)
        px, py = pose.x_m + c * xb - sn * lat, pose.y_m + sn * xb + c * lat
        m = lc.field_margin_m
        return -m <= px <= self.planner.length_m + m and -m <= py <= self.planner.width_m + m

    def _on_target_edge(self, pose: Pose2D, offset_m, angle_deg) -> bool:
        """Whether a vision edge is the run's first line where the turn put the bar (within
        ``edge.max_initial_offset_m`` / ``max_initial_angle_deg`` of the bar's target, no line
        held yet), or a frame the follower would fuse into such a line held since
        (`EdgeFollower.on_target`): with ``localise.on_target_offset_m`` on it is not judged by
        the frame (`_edge_in_field`). The turn was placed from the measured end line, so it put
        the bar there on the ground while the frame kept the last run's along error, now
        sideways: a first run at 10 % slip ended 1.15 m off along, the field's border edge seen
        on target after the turn lay "1.05 m outside the field" and was ignored, and the
        follower steered 13 deg into the crop after the planned edge (truth, seed 4, run 1:
        54 cm RMS). A neighbour's or the gap's edge lies a gap's width from the target."""
        lc, e = self.config.localise, self.edge
        if (lc.on_target_offset_m <= 0 or offset_m is None or angle_deg is None
                or not math.isfinite(offset_m) or not math.isfinite(angle_deg) or abs(angle_deg) > 80.0):
            return False
        meas = edge_to_odom(pose, offset_m, angle_deg, self.camera.forward_m, self.camera.left_m)
        if e.line is None:
            y, a = line_in_vehicle(meas, pose)
            yb = y + self.vehicle.cutter_forward_m * math.tan(a)
            return (abs(yb - e.target_offset_m) <= e.c.max_initial_offset_m
                    and abs(math.degrees(a)) <= e.c.max_initial_angle_deg)
        return e.on_target and e.fuses(meas, pose)

    def _localise_lateral(self) -> None:
        """The tracked vision edge is the run's planned edge: move the frame sideways (and turn
        it, slowly) by a share of their difference at the bar. Side slip moves the vehicle
        where the wheels do not see it; without this the planned-edge fallback, the turns and
        the cut map drift off the ground by up to the crab angle times the distance."""
        lc = self.config.localise
        e = self.edge
        if not lc.enabled or e.line is None or e._tracked_m < lc.settle_m:
            return
        if self.travelled_m > self.expected_run_m() - lc.end_margin_m:
            return  # near the end the edge bends into the corner or ends: not the run's line
        xb = self.vehicle.cutter_forward_m
        planned = self.planned_edge()
        (ym, am), (yp, ap) = (line_in_vehicle(ln, self.pose) for ln in (e.line, planned))
        d = (ym + xb * math.tan(am)) - (yp + xb * math.tan(ap))
        da = (e.line.angle_rad - planned.angle_rad + math.pi) % (2 * math.pi) - math.pi
        # A line locked far from the plan because it was seen steadily says the frame is off
        # (a turn placed by odometry that slip made wrong): it corrects the frame by as much,
        # else the frame, the cut map and the next turns stay that far off the ground.
        lim = lc.persistent_offset_m if e.off_plan else lc.max_offset_m
        if e.on_target and lc.on_target_offset_m > lim:
            # The run's first line, locked where the turn put the bar and held since, is the
            # run's edge: the turn was placed from the end line the cue measured, so it put the
            # vehicle right on the ground while the frame kept the along error the run's end
            # left (under 10 % slip 0.5-1.8 m, sideways after the turn). Gated at max_offset_m,
            # that error was never corrected and grew with side slip run after run (truth,
            # 10 % slip, seed 1: 0.53 m at run 1's start, 1.07 m at its end, 1.1-1.8 m from
            # run 5 on), and every fallback on the plan -- a restart, the planned edge when the
            # line went stale -- drove the bar that far off (run 13: -22.8 deg of steering onto
            # a planned edge 2.1 m beside the edge held a second before).
            lim = lc.on_target_offset_m
        if abs(d) > lim or abs(math.degrees(da)) > lc.max_angle_deg:
            return
        h = self.run.heading_rad
        # Only what vision's own noise does not explain moves the frame (without slip the
        # corrections would be noise, and the cut map would be drawn in a jittering frame).
        k = lc.lateral_gain * math.copysign(max(0.0, abs(d) - lc.lateral_deadband_m), d)
        dh = lc.heading_gain * math.copysign(max(0.0, abs(da) - math.radians(lc.heading_deadband_deg)), da)
        bar = cutter_segment(self.vehicle, self.pose).mean(axis=0)
        self._move_frame(-dh, (float(bar[0]), float(bar[1])), (k * math.sin(h), -k * math.cos(h)))
        self._loc_lat.append(d)

    def _localise_along(self) -> None:
        """A run ended by the cue: the bar is ``_eof_offset_m`` past the planned end line (the
        field's border, or the strip a lap earlier): move the frame along the run by a share of
        the difference (wheel slip makes the wheels over-read)."""
        lc = self.config.localise
        if not lc.enabled or self.config.steering.controller != "edge":
            return
        h = self.run.heading_rad
        ux, uy = math.cos(h), math.sin(h)
        bar = cutter_segment(self.vehicle, self.pose).mean(axis=0)
        ex, ey = self.run.end_xy
        d = (bar[0] - ex) * ux + (bar[1] - ey) * uy - self._eof_offset_m
        if abs(d) > lc.along_max_m and not (lc.along_border_confirmed and self._along_sure_m(d)):
            return
        # The cue's own scatter (+-0.3 m) is not odometry's error: only the part beyond it moves
        # the frame (without slip the odometry is the better of the two).
        k = lc.along_gain * math.copysign(max(0.0, abs(d) - lc.along_deadband_m), d)
        if lc.along_cue_sigma_m > 0 and self.odo_scale > 1.0 and self._end_far_confirmed:
            # Under wheel slip odometry is the worse of the two: the learnt scale is a median of
            # earlier runs and the slip varies about it, by as much as the slip itself at worst,
            # (scale - 1) x the distance driven; an end line that the crop beyond confirms (two
            # measurements agree) is good to along_cue_sigma_m. (One that it does not -- no
            # neighbour, a height drop -- may be a patch or false crop's late onset: the rule above.)
            # Weighed by their variances (09:00, 10 % slip: the frame was 0.37 m off along a 19 m
            # run the cue had ended 2 mm from the real end; the rule above moved it 2 cm, and the
            # rest was sideways for the next run, which ran 49 cm RMS into the crop).
            s_odo = (self.odo_scale - 1.0) * max(self.travelled_m, 0.0)
            w = s_odo ** 2 / (s_odo ** 2 + lc.along_cue_sigma_m ** 2)
            if abs(w * d) > abs(k):
                k = w * d
        self._move_frame(0.0, (0.0, 0.0), (-k * ux, -k * uy))
        if self.cutmap is not None:
            self.cutmap.sweep(None)  # the next sweep starts afresh (no quad across the move)
        self._loc_along.append(d)

    def _along_sure_m(self, d: float) -> bool:
        """Whether an along-run error ``d`` (metres) beyond ``localise.along_max_m`` is still
        odometry's (``localise.along_border_confirmed``): the run ended on the field's border
        (the plan's end line is the border itself, no earlier lap can have moved it), the crop
        beyond confirmed the cue's line (`_end_far_confirmed`: two measurements of the end
        agree, so no wrong cue), and ``d`` lies within the plan's odometry window
        (``eof.plan_overrun_frac`` of the run + ``eof.plan_overrun_m``), which the end was
        accepted in. On the first run the odometry scale is not learnt yet: at 10 % slip the
        wheels over-read 6 % over 20 m, the frame was 1.05 m off along the run at its measured
        end, beyond ``along_max_m``, nothing moved it, and the west run after the turn began
        1.05 m beside its edge (ground-truth observer, seed 4: 54 cm RMS)."""
        if not self._end_far_confirmed:
            return False
        ex, ey = self.run.end_xy
        L, W = self.planner.length_m, self.planner.width_m
        if min(abs(ex), abs(ex - L), abs(ey), abs(ey - W)) >= 0.02:
            return False
        e = self.config.eof
        return abs(d) <= e.plan_overrun_frac * self.plan_run_m() + e.plan_overrun_m

    def _map_edge_line(self) -> EdgeLine | None:
        """The cut/uncut edge on the bar's left in the cut map (odometry frame), or None."""
        if self.cutmap is None:
            return None
        v = self.vehicle
        t = self.edge.target_offset_m
        fwd = v.cutter_forward_m + np.array([0.2, 0.6, 1.0, 1.4, 1.8])
        lat_from = t + 0.8
        lats = self.cutmap.edge_lateral(self._map_pose(), fwd, lat_from, t - 0.9)
        # An edge at the scan's start means the scan began inside the crop: no answer.
        ok = np.isfinite(lats) & (lats < lat_from - 0.03)
        if ok.sum() < 3 or np.ptp(fwd[ok]) < 0.5:
            return None
        k, c = np.polyfit(fwd[ok], lats[ok], 1)
        p = self.pose
        cs, sn = math.cos(p.heading_rad), math.sin(p.heading_rad)
        f0 = v.cutter_forward_m
        y0_ = c + k * f0
        return EdgeLine(p.x_m + cs * f0 - sn * y0_, p.y_m + sn * f0 + cs * y0_, p.heading_rad + math.atan(k))

    def _cutter(self, wanted: bool) -> bool:
        """The cutter runs where it is wanted and, by a trusted map, crop stands under or just
        ahead of the bar (running it over the stubble of an earlier strip only cuts twice)."""
        if not wanted or self.cutmap is None or not self.config.map.cutter_by_map or not self.map_trusted():
            return wanted
        v = self.vehicle
        hw = v.cutter_width_m / 2.0
        # the part of the bar that should be in crop: inner end .. outer end less the overlap
        lat = np.linspace(v.cutter_left_m - hw, v.cutter_left_m + hw - self.config.drive.overlap_m - 0.02, 12)
        lead = self.config.map.cutter_lead_m + abs(self._last_cmd.speed_mps) * self.vehicle.delay_s
        fwd = v.cutter_forward_m + np.linspace(-0.03, lead, 6)
        F, La = np.meshgrid(fwd, lat, indexing="ij")
        p = self.pose
        c, sn = math.cos(p.heading_rad), math.sin(p.heading_rad)
        return bool(self.cutmap.uncut(p.x_m + c * F - sn * La, p.y_m + sn * F + c * La).any())

    def fallback_edge(self) -> EdgeLine:
        """The edge to follow when vision has none: the map's when trusted, else the plan's."""
        if self._map_edge is not None and self.map_trusted():
            return self._map_edge
        return self.planned_edge()

    def _end_windows(self, expected: float) -> tuple[float, float]:
        """(how far before ``expected`` a cue is accepted, how far after it odometry ends the
        run), metres: the plan's fixed windows, narrowed to what the map has earned."""
        e = self.config.eof
        early, late = e.plan_window_m, expected * e.plan_overrun_frac + e.plan_overrun_m
        sig = self.map_sigma_m()
        lag = self._cue_latency_m()
        if sig is not None and self._map_end_m is not None and self.map_trusted():
            w = max(self.config.map.min_window_m, self.config.map.sigma_k * sig)
            early = min(early, w)
            late = min(late, lag + w)
        # Never drive on past the end line farther than field + gap leaves room for the turn
        # (a missed cue at the field's border would otherwise take the vehicle out of the gap).
        late = min(late, max(lag + self.config.map.min_window_m, self._room_past_end_m(expected)))
        return early, late

    def _cue_latency_m(self) -> float:
        """How far past the end line the bar is when the cue ends a run, metres: the
        confirmation's ``fire_offset_m``; with ``eof.predict_line`` the first cue frame's, half a
        frame step on average (a run the cue has not ended by then, and the window, ends by
        odometry: the cue is missing -- false crop holds the corridor --, and the expected line
        is the better guess than a later cue)."""
        e = self.config.eof
        if not e.predict_line or self._frame_step_m is None:
            return e.fire_offset_m
        return min(e.fire_offset_m, 0.5 * self._frame_step_m)

    def _room_past_end_m(self, expected: float) -> float:
        """How far the bar may travel past the expected end line and still leave the turn its
        room inside field + gap (clearance and half a metre), metres."""
        h = self.run.heading_rad
        ux, uy = math.cos(h), math.sin(h)
        bar = cutter_segment(self.vehicle, self.pose).mean(axis=0)
        ahead = (expected - self.travelled_m) / max(self.odo_scale, 1e-6)
        ex, ey = bar[0] + ahead * ux, bar[1] + ahead * uy
        x0, y0, x1, y1 = self.planner.allowed.bounds
        dist = []
        if ux > 1e-6:
            dist.append((x1 - ex) / ux)
        if ux < -1e-6:
            dist.append((x0 - ex) / ux)
        if uy > 1e-6:
            dist.append((y1 - ey) / uy)
        if uy < -1e-6:
            dist.append((y0 - ey) / uy)
        room = min(dist) if dist else math.inf
        return (room - self.config.turn.clearance_m - 0.5) * self.odo_scale

    def _learn_odo_scale(self, travelled: float) -> None:
        # Wheel slip makes odometry read long: each run ended by the vision cue measures the
        # ratio of odometry to planned length. A robust running value scales turns and plans.
        planned = self.plan_run_m() / self.odo_scale
        if planned < 3.0:
            return
        e = self.config.eof
        # The cue fires with the bar past the end line (by ~fire_offset_m after confirmation,
        # by what the cue measured with eof.predict_line): not part of the run
        # (eof.scale_without_latency; without it the scale reads 1.3-2.5 % high with no slip).
        ratio = (travelled - (self._eof_offset_m if e.scale_without_latency else 0.0)) / planned
        if e.slip_from_confirmed_ends and not self._end_confirmed(travelled):
            return
        if 0.9 < ratio < 1.2:
            # Wheel slip only ever makes the wheels over-read: a ratio below 1 is the cue's
            # noise (or an early cue), and taking it would shrink the next runs' expected ends
            # until earlier and earlier cues are accepted.
            self._odo_ratios.append(max(ratio, 1.0) if e.scale_without_latency else ratio)
            self.odo_scale = float(np.median(self._odo_ratios[-5:]))

    def _end_confirmed(self, travelled: float) -> bool:
        """Whether the run's planned length is where this cue-ended run really ended, so that
        travelled / planned measures wheel slip: the run ends on the field's border (nothing cut
        can move that line), or the cut map's end line (where the earlier run really cut) agrees
        with the plan's and with the cue, each within ``localise.along_deadband_m``. A turn
        placed off by an early cue moves the next lap's ends by 0.7-0.9 m: taken as slip, those
        runs pulled the learnt scale from 1.04 to 1.00 at 5-8 % true slip (10 % slip, seed 1),
        and every later turn over-rotated the dead-reckoned heading by 3-7 deg."""
        ex, ey = self.run.end_xy
        L, W = self.planner.length_m, self.planner.width_m
        if min(abs(ex), abs(ex - L), abs(ey), abs(ey - W)) < 0.02:
            return True
        m = self._map_end_m
        if m is None:
            return False
        tol = self.config.localise.along_deadband_m
        return (abs(travelled - self._eof_offset_m - m) <= tol
                and abs(m - self.plan_run_m()) <= tol)

    # ------------------------------------------------------------------ odometry
    def gyro_active(self, t_s: float | None = None) -> bool:
        """Whether the heading comes from the gyroscope now: ``gyro.enabled`` and a yaw-rate
        sample within the last 0.5 s (a source that stops yielding falls back on the wheels)."""
        t = self._t if t_s is None else t_s
        return (self.config.gyro.enabled and self._yaw_t is not None and t is not None
                and t - self._yaw_t <= 0.5)

    def _gyro_turn_rad(self, t_s: float, dt: float, v: float) -> float | None:
        """The heading change the gyroscope measured since its previous sample (rad, CCW +),
        less its learnt bias; None when the gyroscope is not active (no sample for 0.5 s: the
        wheels' heading). A sample is the mean rate since the previous one
        (`wheatnav.interfaces.YawRate`), so it turns the pose by rate x the time between their
        stamps; a tick without a new sample turns it by 0 (the next sample brings that time).
        While the wheels stand at both ends of the tick the vehicle cannot turn (front
        steering, rear drive): the change is 0 and the sample teaches the bias instead
        (``gyro.bias_learn``: a running mean over the first ``bias_tau_s`` standing seconds, then
        an exponential one). With ``gyro.follow`` off the gyroscope turns the pose only in
        TURN_RIGHT (None otherwise: the wheels' heading)."""
        if not self.gyro_active(t_s):
            return None
        y = self._yaw
        if y is None:
            return 0.0
        prev, self._yaw_prev_t = self._yaw_prev_t, y.t_s
        span = dt if prev is None else y.t_s - prev
        if not (0.0 < span <= 0.5):
            return None  # a gap (or a clock step) the sample does not cover: the wheels' tick
        dt = span
        rate = y.yaw_rate_dps
        still = abs(v) < 1e-6 and self._prev_speed is not None and abs(self._prev_speed) < 1e-6
        if still:
            if self.config.gyro.bias_learn:
                self._still_s += dt
                w = dt / min(self._still_s, self.config.gyro.bias_tau_s)
                self.gyro_bias_dps += w * (rate - self.gyro_bias_dps)
            return 0.0
        if not self.config.gyro.follow and self.state is not NavState.TURN_RIGHT:
            return None
        return math.radians(rate - self.gyro_bias_dps) * dt

    def _integrate(self, t_s: float, odo: Odometry | None, yaw_rate: YawRate | None = None) -> None:
        self._yaw = yaw_rate if self.config.gyro.enabled else None
        if self._yaw is not None:
            self._yaw_t = t_s
        if self._t is None:
            if self._yaw is not None:
                self._yaw_prev_t = self._yaw.t_s
            self._t = t_s
            self._history.append((t_s, self.pose))
            self._prev_speed = None if odo is None else odo.speed_mps
            return
        dt = t_s - self._t
        if dt <= 0:
            return
        if odo is not None:
            v, d = odo.speed_mps, odo.steering_deg
        else:  # no encoders: assume the last command was executed
            v = 0.0 if self._last_cmd.stop else self._last_cmd.speed_mps
            d = self._last_cmd.steering_deg
        gyro_rad = self._gyro_turn_rad(t_s, dt, v if odo is not None else math.nan)
        self._prev_speed = v if odo is not None else None
        ds = v * dt
        # Wheel slip: an arc turns by its ground length, shorter than the wheels read by the
        # learnt odometry scale (a 90 deg turn at 10 % slip read from the wheels would be 9 deg
        # too much, and the error would add up turn after turn). Distances stay wheel metres
        # (run lengths and the cut map are kept in them); a scale within the dead band is the
        # cue's noise, not slip.
        if self.config.localise.enabled:
            # The pose is kept in ground metres (the frame lives on the field): the wheels
            # over-read by the learnt scale, straight or on an arc alike.
            ground = ds / self._ground_scale()
            curv = math.tan(math.radians(d)) / self.vehicle.wheelbase_m
        else:
            scale = self.odo_scale if self.odo_scale > 1.0 + self.config.eof.slip_deadband else 1.0
            curv = math.tan(math.radians(d)) / self.vehicle.wheelbase_m / scale
            ground = ds
        if gyro_rad is not None:
            # The gyroscope measures the turn itself, whatever the wheels' slip: the arc of the
            # wheels' (ground-scaled) length that turns by it.
            if abs(ground) > 1e-9:
                pose = arc_step(self.pose, ground, gyro_rad / ground)
            else:
                pose = Pose2D(self.pose.x_m, self.pose.y_m, self.pose.heading_rad + gyro_rad)
        else:
            pose = arc_step(self.pose, ground, curv)
        crab = self.edge.crab_rad if self.config.edge.crab_odometry and self.edge.crab_active else 0.0
        if crab:
            # Side slip: the vehicle creeps sideways (to the same side forward or back) by the
            # learnt crab angle, so that the planned edge and the turns stay on the ground.
            th = 0.5 * (self.pose.heading_rad + pose.heading_rad)
            lat = math.tan(crab) * abs(ground)
            pose = Pose2D(pose.x_m - math.sin(th) * lat, pose.y_m + math.cos(th) * lat, pose.heading_rad)
        self.pose = pose
        self.odo_m += abs(ds) if self.state is NavState.TURN_RIGHT else ds
        if self.cutmap is not None:
            cmd = self._last_cmd
            cutting = cmd.cutter_on and not cmd.stop and ds >= 0.0
            self.cutmap.sweep(cutter_segment(self.vehicle, self._map_pose()) if cutting else None)
        self._t = t_s
        self._history.append((t_s, self.pose))

    def pose_at(self, t_s: float) -> Pose2D:
        """Odometry pose at an earlier time (frame capture), nearest stored sample."""
        best = self.pose
        for t, p in reversed(self._history):
            best = p
            if t <= t_s:
                break
        return best

    # ------------------------------------------------------------------ main step
    def step(self, t_s: float, obs: Any = None, frame_t_s: float | None = None,
             odometry: Odometry | None = None, actuator: ActuatorState = ActuatorState.READY,
             gps_xy: tuple[float, float] | None = None, frame_digest: int | None = None,
             yaw_rate: YawRate | None = None) -> DriveCommand:
        """Advance the navigator to time ``t_s`` and return the command to send.

        Parameters
        ----------
        t_s : float
            Current time, seconds (same clock as the odometry and frames).
        obs : CropObservation-like, optional
            A new vision observation (None when no new frame).
        frame_t_s : float, optional
            Capture time of the frame behind ``obs`` (defaults to ``t_s``).
        odometry : Odometry, optional
        actuator : ActuatorState
        gps_xy : (x, y), optional
            GPS position in field metres (None: no fix this tick).
        frame_digest : int, optional
            Content digest of the frame behind ``obs`` (`wheatnav.camera.digest.frame_digest`,
            computed by the frame source): ``safety.frozen_frames`` equal digests in a row are a
            frozen camera. None: unknown (the frozen check is off for this frame).
        yaw_rate : YawRate, optional
            The phone gyroscope's latest sample (`wheatnav.interfaces.YawRateSource.read`); None:
            no new sample. With fresh samples the heading is integrated from them ([gyro]).
        """
        self.edge.crab_active = self.slip_detected()
        self.edge.odometry_crab = self.edge.crab_active and self.config.edge.crab_odometry
        self._integrate(t_s, odometry, yaw_rate)
        self._odo_steer = None if odometry is None else odometry.steering_deg
        if self._start_t is None:
            self._start_t = t_s
        if gps_xy is not None:
            self._last_gps_t = t_s
        if obs is not None and getattr(obs, "crop_seen", False):
            self._last_crop_t = t_s
        self._note_frame(t_s, obs, frame_digest)
        self._check_faults(t_s, actuator, gps_xy)
        self._check_camera(t_s)
        st = self.state
        if st is NavState.START:
            cmd = self._start(t_s, obs, actuator)
        elif st is NavState.FOLLOW:
            cmd = self._follow(t_s, obs, frame_t_s)
        elif st is NavState.END_OF_FIELD:
            cmd = self._end_of_field(t_s, obs, frame_t_s)
        elif st is NavState.TURN_RIGHT:
            cmd = self._turning(t_s, obs, frame_t_s)
        else:
            cmd = STOP
        if self.state in (NavState.DONE, NavState.STOPPED):
            cmd = STOP
        self._last_cmd = cmd
        self.steer_deg = cmd.steering_deg
        return cmd

    def _note_frame(self, t_s: float, obs, digest: int | None) -> None:
        """Camera health bookkeeping (integers only: the digest is computed by the frame source)."""
        if obs is not None:
            self._last_frame_t = t_s
            self._same_frames = self._same_frames + 1 if digest is not None and digest == self._digest else 1
            self._digest = digest
        # A turn's open-loop segments need no frames (the simulator renders none then): the
        # stale clock starts when frames are wanted again.
        if not self.wants_frames:
            self._frames_wanted_since = None
        elif self._frames_wanted_since is None:
            self._frames_wanted_since = t_s

    def _check_camera(self, t_s: float) -> None:
        """CAMERA_FAULT when no frame arrived for ``camera_timeout_s`` while frames are wanted
        (stalled camera: driving on dead reckoning with the cutter on), or when the last
        ``frozen_frames`` frames carried one digest (a hung camera re-delivering one frame:
        real sensor noise makes consecutive frames differ in some sampled pixel)."""
        sc = self.config.safety
        if self.state in (NavState.DONE, NavState.STOPPED):
            return
        if sc.camera_timeout_s > 0 and self._frames_wanted_since is not None:
            since = self._frames_wanted_since
            if self._last_frame_t is not None:
                since = max(since, self._last_frame_t)
            if t_s - since >= sc.camera_timeout_s:
                self.fire(Event.CAMERA_FAULT, t_s, camera="stale", no_frame_s=round(t_s - since, 3))
                return
        if sc.frozen_frames > 0 and self._digest is not None and self._same_frames >= sc.frozen_frames:
            self.fire(Event.CAMERA_FAULT, t_s, camera="frozen", same_frames=self._same_frames)

    def _check_faults(self, t_s: float, actuator: ActuatorState, gps_xy) -> None:
        sc = self.config.safety
        if self.state in (NavState.DONE, NavState.STOPPED):
            return
        if actuator in (ActuatorState.ESTOP, ActuatorState.FAULT):
            self.fire(Event.ACTUATOR_FAULT, t_s, actuator=actuator.value)
            return
        if self.state is not NavState.START:
            self._left_start = True
        if actuator is ActuatorState.READY:
            self._not_ready_since = None
        else:
            if self._not_ready_since is None:
                self._not_ready_since = t_s
            # Waiting for the controller at the start may take a while; a link lost while
            # driving is stopped sooner (the firmware's own watchdog has stopped the motors).
            limit = (sc.link_lost_s if self._left_start and actuator is ActuatorState.NOT_CONNECTED
                     else sc.connect_timeout_s)
            if t_s - self._not_ready_since >= limit:
                self.fire(Event.ACTUATOR_FAULT, t_s, actuator=actuator.value)
                return
        if gps_xy is not None:
            # Phone GPS wanders by metres: only several fixes in a row far outside count.
            if self._fence.contains(Point(gps_xy)):
                self._outside_fixes = 0
            else:
                self._outside_fixes += 1
                if self._outside_fixes >= sc.geofence_fixes:
                    self.fire(Event.GEOFENCE, t_s, gps_xy=[round(float(v), 2) for v in gps_xy])
                    return
        if sc.require_gps:
            since = self._last_gps_t if self._last_gps_t is not None else self._start_t
            if since is not None and t_s - since >= sc.gps_timeout_s:
                self.fire(Event.NO_GPS, t_s)

    def _start(self, t_s: float, obs, actuator: ActuatorState) -> DriveCommand:
        if actuator is ActuatorState.READY and (obs is None or getattr(obs, "crop_seen", True)):
            if self._last_crop_t is not None or obs is None:
                self._begin_run(t_s)
                self.fire(Event.READY, t_s)
        return DriveCommand(0.0, 0.0, cutter_on=False)

    def _cue_band_for(self, run) -> tuple[float, float]:
        """Lateral band (vehicle frame, + left, metres) of the end-of-field cue: from 0.3 m inside
        the bar's outer end (0.2 m inside the crop edge; as much more as the run's overlap is
        above the configured one, so the band never reads the gap beside an overhanging first
        lap) to 0.15 m inside the bar's inner end."""
        v = self.vehicle
        hw = v.cutter_width_m / 2.0
        more = max(0.0, run.overlap_m - self.config.drive.overlap_m)
        return (v.cutter_left_m + hw - 0.3 - more, v.cutter_left_m - hw + 0.15)

    def _begin_run(self, t_s: float) -> None:
        self.run_start_odo_m = self.odo_m
        self._run_t0 = t_s
        self._last_crop_t = None
        self.eof.reset()
        self.eof_ahead.reset()
        self.eof_flag.reset()
        self.edge.reset()
        self.centroid.reset()
        self._map_end_m = None
        self._map_edge = None
        self._patch_line_m = None
        self._patch_held = False
        self._held_clear = 0
        if len(self._lat_diffs) >= 10:
            self._lat_stat.append(float(np.median(self._lat_diffs)))
        self._lat_diffs = []
        self._update_map()

    # ------------------------------------------------------------------ FOLLOW
    def edge_measurement(self, obs, far: bool = True) -> tuple[float | None, float | None]:
        """Vision's edge as (offset at the camera's foot point, m, + left; angle, deg, + CCW).

        Vision takes every crop pixel for a ground point. That holds for the foot of the
        stand's side face, which the camera sees while the edge line passes right of its foot
        point. When the line passes left of it (the camera looks down on the stand: on target
        the edge runs right under the camera, so after any small error or heading change),
        the boundary seen is the top of the crop, projected ``H / (H - h)`` times as far out
        (camera height H, crop height h; the line's direction is kept). So a positive offset
        is divided by that factor for ``edge.crop_height_m`` (0.7 m: 2.0 at 1.4 m, which is
        what the whole boundary's fit over-reads for 0.85-1 m wheat: its near rows show the
        stand's front corner at the bar, which dilutes the far rows' 2.6-3.5 x). Only up to
        ``edge.top_view_band_m`` of raw offset, where the crop edge near its target is, and
        tapered back to the raw offset at twice that: a straw heap, a straw line or the gap's
        weeds lying on the ground a decimetre or more to the left stay where the follower's
        outlier gate and the map's gate find them (halved, a heap beside the edge was fused
        and followed: seed 3). Beyond the band, with ``far`` and ``edge.top_view_far``, an edge
        whose stand reaches the camera's foot in the mask is undone too (`_top_view_far_seen`).
        """
        off = getattr(obs, "edge_offset_m", None)
        ang = getattr(obs, "edge_angle_deg", None)
        k = self._top_view_factor
        if off is None or ang is None or off <= 0.0 or k <= 1.0:
            return off, ang
        band = self.config.edge.top_view_band_m
        if off <= band:
            return off / k, ang
        if far and self._top_view_far_seen(obs):
            # Crop stands between the camera's foot and the boundary seen: the camera looks
            # down on the stand, so the boundary is its top, however far out (a run that
            # starts with the bar 0.2-0.7 m inside the crop, after a turn under slip or an
            # early end, read the edge 2.5-3 x too far: refused as far from the plan, or
            # locked and steered at at full approach, overshooting into a wave the next laps
            # followed). A heap or a weed line on the ground left of the edge has stubble there.
            # Beyond the band the near rows no longer dilute the far rows' factor: that part is
            # undone for the taller `top_view_far_height_m` (reading an edge too near only slows
            # the approach; too far, the follower overshoots it into the cut strip).
            return band / k + (off - band) / self._top_view_far_factor, ang
        # tapered back to the raw offset at twice the band: a jump to something on the ground
        # far left (a straw heap beside the edge) meets the follower's outlier gate as before
        return (off if off >= 2.0 * band else band / k + (off - band) * (2.0 - 1.0 / k)), ang

    def _top_view_far_seen(self, obs) -> bool:
        """Whether `edge_measurement` reads ``obs``'s edge as the top of a stand beyond the
        top-view band (`edge.top_view_far`: crop between the camera's foot and the edge, the
        edge within ``edge.max_initial_angle_deg`` of the heading: a steeper one is a corner's)."""
        off = getattr(obs, "edge_offset_m", None)
        ang = getattr(obs, "edge_angle_deg", None)
        if (not self.config.edge.top_view_far or off is None or ang is None or self._top_view_factor <= 1.0
                or not math.isfinite(off) or off <= self.config.edge.top_view_band_m
                or not math.isfinite(ang) or abs(ang) > self.config.edge.max_initial_angle_deg):
            return False
        return self._crop_under_view(obs, off, ang)

    def _crop_under_view(self, obs, off_m: float, ang_deg: float) -> bool:
        """Whether ``obs.mask`` shows crop on the ground between the camera's foot line and the
        edge seen at ``off_m`` / ``ang_deg`` (at 15-45 % of the way, 1.2-1.8 m ahead of the
        camera; at least 8 of those 9 points): then the edge is the top of a stand the camera
        looks down on. False without a mask or with points outside the image."""
        mask = getattr(obs, "mask", None)
        if mask is None or np.ndim(mask) != 2:
            return False
        rows_px, cols_px = np.shape(mask)
        cam = self._mask_camera
        if cam is None or (cam.width, cam.height) != (cols_px, rows_px):
            cam = self.camera if (self.camera.width, self.camera.height) == (cols_px, rows_px) \
                else self.camera.scaled(cols_px, rows_px)
            self._mask_camera = cam
        ahead = np.array([1.2, 1.5, 1.8])[:, None]
        frac = np.array([0.15, 0.3, 0.45])[None, :]
        lat = frac * (off_m + ahead * math.tan(math.radians(ang_deg)))
        r, c = cam.ground_to_pixel(cam.forward_m + np.broadcast_to(ahead, lat.shape), cam.left_m + lat)
        if not (np.isfinite(r).all() and np.isfinite(c).all()):
            return False
        ri, ci = np.rint(r).astype(int), np.rint(c).astype(int)
        if ri.min() < 0 or ci.min() < 0 or ri.max() >= rows_px or ci.max() >= cols_px:
            return False
        return int((np.asarray(mask)[ri, ci] > 0).sum()) >= ri.size - 1

    def _steering(self, t_s: float, obs, frame_t_s: float | None, measure: bool = True) -> float:
        dt = 0.0 if self._history is None or len(self._history) < 2 else (
            self._history[-1][0] - self._history[-2][0])
        if self.config.steering.controller == "edge":
            end = getattr(obs, "edge_end_m", None) if obs is not None else None
            if end is not None and end < self.config.edge.min_edge_length_m:
                measure = False  # the edge ends right ahead (field end, corner): keep the last line
            if obs is not None and measure:
                pose = self.pose_at(frame_t_s if frame_t_s is not None else t_s)
                prior = self._map_edge if self.map_trusted() else None
                off, ang = self.edge_measurement(obs)
                if not self._edge_in_field(pose, off, ang) and not self._on_target_edge(pose, off, ang):
                    off = ang = None  # the neighbouring field's edge or the gap's, not this crop's
                # A far edge whose crop reaches the camera's foot is this run's stand (the gap's far
                # crop, a neighbour or an earlier lap's straw line have ground between): the frame is
                # off (an early end, side slip in the turn), not the line, so the plan does not gate it.
                gate = self.config.localise.enabled and not (
                    self.config.edge.top_view_over_plan and self._top_view_far_seen(obs))
                used = self.edge.measure(pose, off, ang, t_s,
                                         prior=prior, prior_gate_m=self.config.map.edge_gate_m,
                                         plan=self.planned_edge() if gate else None,
                                         plan_gate_m=self.config.localise.plan_gate_m)
                if (used and not gate and self.config.localise.enabled and self.edge._tracked_m == 0.0
                        and not self.edge._near(self.edge.line, pose, self.planned_edge(),
                                                self.config.localise.plan_gate_m)):
                    # Locked that far from the plan: the frame is off by as much (as for a line
                    # seen steadily), so localisation may move it that far. Left within max_offset_m,
                    # the frame stayed 0.55-0.7 m off after the run converged on the stand, and
                    # the next turns and ends were placed from it (12:00 10 % slip: 3 boundary
                    # violations).
                    self.edge.off_plan = True
                if used and t_s >= self.edge.distrust_until_t:
                    self._localise_lateral()
                if used and self._map_edge is not None and self.edge.line is not None:
                    xb = self.vehicle.cutter_forward_m
                    (y1, a1), (y2, a2) = (line_in_vehicle(ln, self.pose) for ln in (self.edge.line, self._map_edge))
                    self._lat_diffs.append(abs(y1 + xb * math.tan(a1) - y2 - xb * math.tan(a2)))
            d = self.edge.steer(self.pose, dt, t_s, fallback=self.fallback_edge())
        else:
            if obs is not None:
                self.centroid.measure(getattr(obs, "steering_error", None), getattr(obs, "crop_seen", False))
            d = self.centroid.steer()
        lim = self.vehicle.max_steer_deg
        return 0.0 if d is None else max(-lim, min(lim, d))

    def _follow(self, t_s: float, obs, frame_t_s: float | None) -> DriveCommand:
        cfg = self.config
        if obs is not None:
            self._update_map()
        steer = self._steering(t_s, obs, frame_t_s)
        travelled = self.travelled_m
        expected = self.expected_run_m()
        early_w, late_w = self._end_windows(expected)
        predict = cfg.eof.predict_line
        if obs is not None:
            if self._frame_odo_m is not None and 0.0 < self.odo_m - self._frame_odo_m < 1.0:
                step = self.odo_m - self._frame_odo_m
                self._frame_step_m = step if self._frame_step_m is None else 0.8 * self._frame_step_m + 0.2 * step
            self._frame_odo_m = self.odo_m
            d, h = bar_front_signal(obs, self.camera, *self._cue_band,
                                    min_height_m=cfg.eof.front_min_height_m)
            self.last_cue = (d, h)
            # where the frame was taken (the cue measures the end line there)
            lag = 0.0 if frame_t_s is None or not predict else max(0.0, t_s - frame_t_s) * abs(self._last_cmd.speed_mps)
            at = travelled - lag * self.odo_scale
            far = self._far_line_m(obs, at) if predict else None
            bar_cue = self.eof.cue(d, h)
            ev_bar = self.eof.update(d, h, at, far_line_m=far)
            ev2 = self.eof_ahead.update(getattr(obs, "crop_distance_m", None),
                                        getattr(obs, "apparent_height_px", None), at)
            if self.run.overlap_m > cfg.drive.overlap_m + 1e-9:
                ev2 = None  # an overhanging run (planner): the camera's centre line looks at the gap
            if predict and cfg.eof.vision_flag:
                self.eof_flag.note("vision_end" if getattr(obs, "end_of_field", False) else "", at)
            if (ev2 is not None and ev_bar is None and cfg.eof.ahead_needs_bar and not bar_cue
                    and self._window_expected_m(expected) - early_w <= travelled < expected):
                # Straight ahead of the camera lies the cut/uncut edge, with the stubble and the
                # vehicle's shadow beside it: false crop there that comes and goes makes that
                # front jump while the corridor the bar will cut still holds crop. In the
                # window before the expected end line, where a cue would be taken, the
                # straight-ahead cue only seconds the bar's corridor (it may come a frame
                # earlier); past the line it ends the run alone (false crop can hold the
                # corridor's front at the image bottom after the real end, too); earlier
                # still it is rejected as any early cue.
                self.eof_ahead.defer()
                ev2 = None
                self.log.deferred_eof.append({"t_s": round(t_s, 3), "run": self.run_index,
                                              "travelled_m": round(travelled, 3)})
            ev = ev_bar or ev2
            if ev is not None and predict and self._line_ahead(expected, early_w, late_w):
                # The crop beyond says the end line is still ahead (the corridor lost its crop
                # before it): the run goes on to the line (below), neither ended nor rejected;
                # the confirmation is kept (should the line stop holding, the cue fires at once).
                (self.eof if ev is ev_bar else self.eof_ahead).defer()
                ev = None
            if ev is not None:
                if self._cue_early(travelled, expected, early_w) and (
                        ev is not ev_bar or self._consistent_line_m(expected, early_w) is None):
                    self.log.rejected_eof.append({"t_s": round(t_s, 3), "run": self.run_index,
                                                  "travelled_m": round(travelled, 3), "reason": ev.reason})
                    self.eof.rearm()
                    self.eof_ahead.rearm()
                    if ev is ev_bar and self.config.edge.distrust_on_no_crop:
                        # No crop in front of the bar in mid-run: the bar is off the crop, so
                        # the edge being followed is not the cut/uncut edge (straw, a heap, the
                        # field boundary). Fall back on the planned edge for a while.
                        self.edge.distrust(self.fallback_edge(), t_s)
                else:
                    if ev is ev2 and predict and cfg.eof.held_ahead_cue and bar_cue and not self._patch_held:
                        # The corridor cues on this frame too: where it places the end line (its
                        # onset, with the crop beyond where the plan puts it for that line) is the
                        # measurement; the straight-ahead cue's onset, earlier, is not (16:00, 10 %
                        # slip, lap 2 east: the corridor's onset 0.04 m from the real end, the
                        # straight-ahead cue's 0.5 m before it).
                        bl = self.eof.predicted_line_m(self._max_line_m(expected, late_w), self._past_run_m(expected))
                        tr = self.eof.track
                        if (bl is not None and bl <= travelled and tr.far
                                and abs(tr.far[-1][1] - bl) <= cfg.eof.far_tol_m
                                and self._line_in_windows(bl, expected, early_w, late_w)):
                            return self._end_detected(t_s, travelled, self.eof.track.reason, "vision",
                                                      line_m=bl, predicted=True)
                    patch = self._patch_end_m(expected, early_w, late_w) if predict else None
                    held = patch is None and predict and cfg.eof.held_line_to_window and (
                        self._patch_held  # (the straight-ahead cue's line as well: no neighbour, seed 1)
                        or ((ev is ev_bar or (cfg.eof.held_ahead_cue and travelled < expected))
                            and ev.line_m is not None and not self._held_line_m(ev.line_m)[1]))
                    # (eof.held_ahead_cue: the straight-ahead cue's onset before the window is no
                    # measurement either; it ended the run at the window's start, 0.79 m before the
                    # end at 16:00, 10 % slip, where the neighbour's front put the line 0.06 m
                    # from it two frames later: held, the crop beyond can place the line. Past the
                    # expected line it ends the run as before: eof.held_end_at_expected.)
                    if held:
                        # The corridor's cue held from before the early window, and no crop
                        # beyond confirms its onset (nothing stands beyond the field): a patch
                        # before the end or the end, vision cannot tell. The run goes on to the
                        # expected line (the plan's, or the trusted map's), where the turn is
                        # placed, unless crop comes back first (a patch, then the real cue).
                        patch = max(expected, travelled)
                    if patch is None:
                        return self._end_detected(t_s, travelled, ev.reason, "vision", line_m=ev.line_m)
                    self._patch_held = held
                    # The cue's line lies before the window and the crop beyond stands farther
                    # than the plan puts it for that line: a patch the corridor lost its crop
                    # to (unripe plants, weeds, bare ground) before the end, whose real line
                    # is still ahead. The run goes on to the expected line (below).
                    if self._patch_line_m is None:
                        self.log.deferred_eof.append({"t_s": round(t_s, 3), "run": self.run_index,
                                                      "travelled_m": round(travelled, 3),
                                                      "patch_to_m": round(patch, 3)})
                    self._patch_line_m = patch
                    (self.eof if ev is ev_bar else self.eof_ahead).defer()
        if self._patch_line_m is not None and self.eof.track.frames == 0:
            # crop in the corridor again: the patch is behind the bar -- for a held cue once it
            # has stayed for as many frames as a cue needs to fire (a single frame of crop in the
            # thinning end of the stand cancelled it, and the cue's next onset, 1.5 cm inside the
            # early window, placed the first turn 0.5 m short: no neighbour, seed 1)
            if obs is not None:
                self._held_clear += 1
            if not self._patch_held or self._held_clear >= cfg.eof.confirm_frames:
                self._patch_line_m = None
                self._patch_held = False
        elif obs is not None:
            self._held_clear = 0
        if self._patch_held and obs is not None and cfg.eof.held_far_line:
            far = self._held_far_line_m(expected, early_w, late_w)
            if far is not None:
                # The crop beyond now places the end line: the held cue is measured after all.
                self._patch_line_m = far
                self._patch_held = False
        if self._patch_line_m is not None and travelled >= self._patch_line_m:
            return self._end_detected(t_s, travelled, self.eof.track.reason or "patch", "vision",
                                      line_m=self._patch_line_m, predicted=True,
                                      measured=not self._patch_held)
        if predict and not self._patch_held and travelled >= min(cfg.eof.min_run_m, expected - early_w):
            # (a run shorter than the settling distance ends at its line too: the windows judge it)
            line, reason = self._predicted_line(expected, late_w)
            if line is not None and travelled >= line and self._line_in_windows(line, expected, early_w, late_w):
                # The bar has reached the end line the cue measured, and the line is where the
                # plan / the cut map expect it: the run ends here, without the confirmation's
                # latency (a line outside the windows waits for the confirmed cue, and is then
                # judged as before).
                return self._end_detected(t_s, travelled, reason, "vision", line_m=line, predicted=True)
        if cfg.eof.plan_window_m > 0 and travelled > expected + late_w:
            return self._end_detected(t_s, travelled, "planned_length", "odometry")
        if (cfg.eof.plan_window_m > 0 and expected + cfg.eof.fire_offset_m < cfg.eof.min_run_m
                and travelled > expected + cfg.eof.fire_offset_m):
            # A run shorter than the cue's settling distance (eof.min_run_m): the cue cannot fire
            # before the bar is past the end line, so odometry ends it where the cue would have
            # (a 0.8 m last-lap run otherwise ran on 1 m to the first cue allowed: 10 % slip,
            # small field).
            return self._end_detected(t_s, travelled, "planned_length", "odometry")
        # No crop: the field is finished, or something is wrong.
        since = self._last_crop_t if self._last_crop_t is not None else self._run_t0
        if t_s - since >= cfg.safety.done_no_crop_s and self._plan_nearly_done():
            self.fire(Event.FIELD_FINISHED, t_s, reason="no crop after the last turn")
            return STOP
        if t_s - since >= cfg.safety.no_crop_timeout_s:
            self.fire(Event.NO_CROP, t_s)
            return STOP
        # The run starts with the bar margin_m back inside the strip just cut: the cutter
        # starts just before the crop.
        cutter = self.run.index == 0 or travelled >= cfg.turn.margin_m - cfg.turn.cutter_lead_m
        return DriveCommand(steer, cfg.drive.speed_mps, cutter_on=self._cutter(cutter))

    def _patch_end_m(self, expected: float, early_w: float, late_w: float) -> float | None:
        """Where a run goes on to whose confirmed cue places its end line before the window
        (``eof.patch_to_expected``): the expected end line, when on the last three frames the
        bar's corridor saw crop beyond farther than the plan puts the neighbouring crop for the
        cue's onset (by more than ``far_tol_m``), within ``far_tol_m`` of each other (a line
        that creeps with the vehicle counts, as the vehicle's shadow blurs the far front but
        does not bring it nearer) and within the late window; else None.

        Such a cue is a patch before the end -- unripe plants at a corner, weeds, bare ground
        -- that the corridor lost its crop to. Ending there put the next run up to 1 m beside
        its line (10 % slip, 09:00: the SW corner's unripe patch 0.7 m before the end, the
        next run 63.8 cm RMS off). A cue inside the window keeps its line (at the real end the
        vehicle's shadow can move the far front as well)."""
        c = self.config.eof
        if not c.patch_to_expected or c.plan_window_m <= 0:
            return None
        tr = self.eof.track
        on = tr.onset_line_m()
        if on is None or tr.frames == 0 or not tr.far:
            return None
        end = self._window_expected_m(expected)
        if on >= end - early_w:
            return None
        # The last three frames' crop beyond, all farther and within far_tol_m of each other: a
        # blurred front creeps with the vehicle, a front that jumps metres from frame to frame
        # is no crop beyond at all (12:00, 10 % slip, seed 2: 16.8 -> 20.3 m in three frames at
        # a real end the plan had 0.85 m long).
        lines = [f for _, f in tr.far[-3:]]
        if len(lines) < 3 or max(lines) - min(lines) > c.far_tol_m:
            return None
        return end if on + c.far_tol_m < min(lines) and max(lines) <= self._max_line_m(expected, late_w) else None

    def _held_far_line_m(self, expected: float, early_w: float, late_w: float) -> float | None:
        """The end line the crop beyond places while a held cue (``eof.held_line_to_window``)
        goes on to the expected line, else None: three frames of it agree within ``far_agree_m``
        and stay put while the vehicle moves (`CueTrack.far_line_m`), the line lies more than
        ``far_tol_m`` past the cue's onset (the corridor lost its crop before the end) and inside
        the windows about the expected line.

        That is session 4's "the line is still ahead" measurement (`EndOfFieldDetector.
        predicted_line_m`), which a held cue skipped: when the confirmation comes a frame before
        the crop beyond is steady (its first frame sees the neighbour's front only in part), the
        cue was held and carried to the expected line, which wheel slip had put short of the
        end. Why: 09:00, 10 % slip: at the south-west corner the remaining stand, seen side-on
        with its stems greener than the heads, left the corridor 0.84 m before the end; the
        neighbouring field then put the line 0.02 m from the real end on every later frame, but
        the held cue ended the run at the plan's line, 0.26 m short and unmeasured, and the next
        run started 0.4 m inside the crop (49.9 cm RMS). With nothing beyond (no neighbouring
        field) no crop beyond places a line and the held cue is kept."""
        c = self.config.eof
        tr = self.eof.track
        on = tr.onset_line_m()
        far = tr.far_line_m(c.far_agree_m)
        if on is None or far is None or tr.frames == 0 or far <= on + c.far_tol_m:
            return None
        return far if self._line_in_windows(far, expected, early_w, late_w) else None

    def _late_far_line_m(self, line_m: float, travelled: float) -> float | None:
        """The end line the crop beyond places behind a cue's late onset ``line_m`` (distance
        driven), else None (``eof.late_far_line``): three frames of it agree within
        ``far_agree_m`` and stay put while the vehicle moves (or a single frame's lies within
        ``far_tol_m`` of the expected end line), the line lies more than
        ``far_tol_m`` before the onset and behind the bar, and inside the windows about the
        expected end line.

        False crop at the image bottom -- lying straw and stubble bright in the noon sun, the
        edge of the vehicle's own shadow -- can hold the corridor's front at the bar after the
        end: the onset came 0.9 m past the real end (12:00, 5 % slip, seed 7, lap 3 west), the
        turn was placed from it and the next laps derailed; the neighbouring field's front put
        the line 0.02-0.06 m from the real end on all three frames. A hole in the stand has the
        stand's rest beyond it, whose line lies a gap's width or more behind the bar: outside
        the windows, unless the hole is at the very end."""
        c = self.config.eof
        tr = self.eof.track
        if tr.frames == 0 or not tr.far:
            return None
        expected = self.expected_run_m()
        early_w, late_w = self._end_windows(expected)
        far = tr.far_line_m(c.far_agree_m)
        if far is None and abs(tr.far[-1][1] - self._window_expected_m(expected)) <= c.far_tol_m:
            # A run the straight-ahead cue ends alone past the expected line (its corridor's cue on
            # its first frame): a single frame's crop beyond, where the plan puts the end line too
            # (two of the three agree; lap 3's south run at 09:00, 10 % slip: 0.06 m from the real
            # end, the onset 0.83 m past it). A first frame seeing only part of the neighbour's
            # front reads nearer, metres before the expected line (0.84 m short at 10 % slip).
            far = tr.far[-1][1]
        if far is None or far >= line_m - c.far_tol_m or far > travelled:
            return None
        return far if self._line_in_windows(far, expected, early_w, late_w) else None

    def _consistent_line_m(self, expected: float, early_w: float) -> float | None:
        """The cue's onset line when the crop beyond confirms it, else None: three frames' crop
        beyond, steady while the vehicle moves, put the end line within ``far_agree_m`` of the
        onset (the neighbouring field stands where the plan puts it for this line), and the line
        lies at most ``eof.consistent_window_m`` before the early window.

        Such an end is real even before the window: the plan's line is what is off (a turn
        placed beside its line under slip moved the next run's start 1.1 m along: 10 % slip,
        12:00, two runs; the cue was rejected as early, then accepted in the window, 0.64 m past
        the line). A hole in the stand would need crop beyond it at the neighbour's distance to
        within ``far_agree_m``."""
        c = self.config.eof
        if c.consistent_window_m <= 0 or c.plan_window_m <= 0:
            return None
        tr = self.eof.track
        on = tr.onset_line_m()
        far = tr.far_line_m(c.far_agree_m)
        if on is None or far is None or tr.frames == 0 or abs(far - on) > c.far_agree_m:
            return None
        lo = self._window_expected_m(expected) - early_w - c.consistent_window_m
        return on if on >= lo else None

    def _window_expected_m(self, expected: float) -> float:
        """The end line the early window is counted back from (distance driven): the expected
        one, or the untrusted cut map's where `_cue_early` opens the window there."""
        m = self._map_end_m
        if (self.config.map.end_window_untrusted and m is not None
                and expected - self.config.localise.along_max_m <= m < expected):
            return m
        return expected

    def _cue_early(self, travelled: float, expected: float, early_w: float) -> bool:
        """Whether a cue at ``travelled`` comes too early to end the run: before the expected end
        line less the early window -- and, with ``map.end_window_untrusted``, before the cut
        map's end line less that window too while the map is not trusted. The map's line is
        where the earlier run really cut: a turn placed off by an early cue (a bare or unripe
        patch at a corner, under slip) moves the next lap's end 0.6-1 m before the plan's, and
        the real cue there was rejected and the run ended 2 m late. Only a map line within
        ``localise.along_max_m`` of the plan's counts: farther, the untrusted map is wrong (a
        turn's own sweep or an overrun cut ahead; taken, a cue 1.8 m into a 9.5 m run ended it)."""
        if self.config.eof.plan_window_m <= 0:
            return False
        return travelled < self._window_expected_m(expected) - early_w

    def _plan_nearly_done(self) -> bool:
        if self.run_index == 0:
            return False
        swath = self.vehicle.cutter_width_m - self.config.drive.overlap_m
        left = self.planner.remaining_area_m2(self.run_index - 1)
        return left <= 2.0 * swath * max(self.run.length_m, 1.0)

    def _far_line_m(self, obs, travelled_m: float) -> float | None:
        """Where the crop front in the bar's corridor puts the end line if it is the crop beyond
        the field's end (distance driven, odometry metres): the plan knows how far beyond the
        run's end line that is (the strips already cut between it and the field's border, then
        the gap). Without the mask's column extents (an observation that has only the
        straight-ahead crop-front distance) that distance, with ``eof.far_from_distance``; None
        without either, or without crop in the corridor."""
        fwd = bar_front_forward_m(obs, self.camera, *self._cue_band,
                                  min_height_m=self.config.eof.front_min_height_m)
        if (fwd is None and self.config.eof.far_from_distance and getattr(obs, "bottom_rows", None) is None
                and getattr(obs, "crop_distance_m", None) is not None):
            # No per-column extents: the cue itself is the straight-ahead crop front
            # (`bar_front_signal` falls back on it), so is the crop beyond. Without it a patch
            # before the end (a bare or unripe corner) and the end itself looked the same.
            fwd = self.camera.forward_m + float(obs.crop_distance_m)
        if fwd is None:
            return None
        ahead = fwd - self.vehicle.cutter_forward_m - self._beyond_end_m()
        return travelled_m + ahead * self.odo_scale

    def _beyond_end_m(self) -> float:
        """Ground distance from the run's planned end line to the nearest crop beyond it that is
        not this field's: to the field's border along the run, plus the gap, metres."""
        r = self.run
        ux, uy = math.cos(r.heading_rad), math.sin(r.heading_rad)
        ex, ey = r.end_xy
        dist = []
        if ux > 1e-6:
            dist.append((self.planner.length_m - ex) / ux)
        if ux < -1e-6:
            dist.append(-ex / ux)
        if uy > 1e-6:
            dist.append((self.planner.width_m - ey) / uy)
        if uy < -1e-6:
            dist.append(-ey / uy)
        return max(0.0, min(dist) if dist else 0.0) + self.planner.gap_m

    def _line_ahead(self, expected: float, early_w: float, late_w: float) -> bool:
        """Whether the bar's corridor cue puts the end line still ahead of the bar, inside the
        windows about the expected one."""
        line = self.eof.predicted_line_m(self._max_line_m(expected, late_w), self._past_run_m(expected))
        return (line is not None and line > self.travelled_m
                and self._line_in_windows(line, expected, early_w, late_w))

    def _line_in_windows(self, line: float, expected: float, early_w: float, late_w: float) -> bool:
        """Whether a measured end line (distance driven) lies inside the windows about the
        expected one (always, without a plan window)."""
        return self.config.eof.plan_window_m <= 0 or expected - early_w <= line <= expected + late_w

    def _max_line_m(self, expected: float, late_w: float) -> float:
        """The farthest an end line can be (distance driven): the late window's end, or never
        past it without a plan window."""
        return expected + late_w if self.config.eof.plan_window_m > 0 else math.inf

    def _past_run_m(self, expected: float) -> float:
        """The far line (distance driven) at or beyond which crop seen in the corridor stands
        past the run's expected end line by more than ``eof.leftover_margin_m`` (the crop
        beyond lies `_beyond_end_m` past the line it places), so is not this run's; inf with a
        negative margin (off). The margin covers the expected line's own error under slip: a
        hole 0.4 m past it was this run's stand (09:00, 10 % slip)."""
        margin = self.config.eof.leftover_margin_m
        if margin < 0:
            return math.inf
        return expected + margin - self._beyond_end_m() * self.odo_scale

    def _predicted_line(self, expected: float, late_w: float) -> tuple[float | None, str]:
        """(end line, reason) the cues place, or (None, ""): the bar's corridor first; vision's
        own end flag (``predict_frames`` frames) while the corridor shows no cue (false crop --
        the vehicle's shadow on the stubble -- can hold the corridor's front after the end)."""
        line = self.eof.predicted_line_m(self._max_line_m(expected, late_w), self._past_run_m(expected))
        if line is not None:
            return line, self.eof.track.reason
        if self.eof.track.frames == 0 and self.eof_flag.frames >= self.config.eof.predict_frames:
            return self.eof_flag.onset_line_m(), "vision_end"
        return None, ""

    def _held_line_m(self, line_m: float) -> tuple[float, bool]:
        """(end line, whether the cue measured it) for a run's ending cue whose line is
        ``line_m`` (distance driven). A line before the early window (`_cue_early`) is the onset
        of a cue that held from a stretch before the end -- a weed or unripe patch, a bare
        strip: rejected as early there, then taken when the window opened --, no measurement of
        the end line: the line is put at the window's start (where the run ended; the turn
        starts from it) and the frame (`_localise_along`), the map's agreement and the odometry
        scale learn nothing from it. Unless the crop beyond places the end line at that onset
        too (the neighbouring field where the plan puts it: then the plan is what is off, as
        under wheel slip), and inside the window, the line is the cue's, measured. With
        ``eof.held_before_plan_window`` "before the window" means before the plan's own window
        (``eof.plan_window_m``), not before the one a trusted cut map narrowed; with
        ``eof.held_end_at_expected`` a held line is the expected line, or the bar's position
        where it is short of it (never before the window's start).

        With nothing standing beyond the field no crop beyond can say so: the onset 0.66 m
        behind the bar at the south-west corner's patch was read as the bar being that far past
        the line, `_localise_along` moved the frame 0.46 m along the run, i.e. sideways for the
        next one, and the trusted map then gated the real edge out and drove the next run
        35-45 cm into the crop (no neighbour, ground-truth observer: 32.8 cm RMS)."""
        expected = self.expected_run_m()
        early_w, _ = self._end_windows(expected)
        c = self.config.eof
        lo = self._window_expected_m(expected) - early_w
        if c.plan_window_m <= 0 or line_m >= lo:
            return line_m, True
        if c.held_before_plan_window and line_m >= self._window_expected_m(expected) - c.plan_window_m:
            # Inside the plan's own window, before only the one a trusted map narrowed (0.15 m,
            # less than the cue's own confirmation): a fresh cue at an end the frame has 0.3 m
            # off is as likely as a patch. Not taken, the frame stayed 0.3 m off along the run
            # and the next run ran 36.9 cm RMS (8 weed patches: the onset 4 cm from the end).
            return line_m, True
        tr = self.eof.track
        if tr.far and abs(tr.far[-1][1] - line_m) <= self.config.eof.far_tol_m:
            return line_m, True
        if c.held_end_at_expected:
            # The turn starts from the expected line, or from the bar where it has not reached it
            # (as a held corridor cue's run, which goes on to that line): the window's start lies
            # up to the whole window behind a bar that a straight-ahead cue stopped past the
            # expected line (north 90, the last lap's 2.25 m west run: the bar 0.65 m "past the
            # line", truth 0.04 m; the turn placed 0.38 m short, the next run 10.4 cm RMS).
            return max(lo, min(self.travelled_m, expected)), False
        return lo, False

    def _end_detected(self, t_s: float, travelled: float, reason: str, source: str,
                      line_m: float | None = None, predicted: bool = False,
                      measured: bool = True) -> DriveCommand:
        self._eof_odo_m = self.odo_m
        self._eof_source = source
        self._eof_expected_m = self.expected_run_m()
        e = self.config.eof
        # How far the bar is past the end line: what the cue measured (eof.predict_line), else the
        # confirmation's typical latency. A measured line farther back than that latency plus the
        # early window is no end line: the cue held through rejections from a bare stretch or a
        # lost vehicle (under slip a turn planned from such an onset went 7 m back).
        line = line_m
        late = None
        if measured and line is not None and source == "vision" and e.late_far_line:
            late = self._late_far_line_m(line, travelled)
            if late is not None:
                line = late
        if measured and line is not None and source == "vision" and e.held_line_to_window:
            line, measured = self._held_line_m(line)
        off = None if not e.predict_line or line is None else max(travelled - line, 0.0)
        # (a line the crop beyond placed behind a late onset lies inside the windows: its offset
        # is a measurement, however far the false crop held the corridor)
        self._eof_offset_m = (off if off is not None and (late is not None or off <= e.fire_offset_m + e.plan_window_m)
                              else e.fire_offset_m)
        tr = self.eof.track
        # whether the crop beyond stands where the plan puts it for the line taken: two
        # measurements of the end line agree (`_localise_along` weighs such a line by its scatter)
        self._end_far_confirmed = bool(source == "vision" and measured and line is not None and tr.far
                                       and abs(tr.far[-1][1] - line) <= e.far_tol_m)
        # A held cue's line is no measurement of the end: the turn starts from it, nothing learns from it.
        learn = source == "vision" and measured
        if learn and self.config.eof.learn_slip:
            self._learn_odo_scale(travelled)
        map_end = self._map_end_m
        if learn and map_end is not None:
            self._map_resid.append(travelled - self._eof_offset_m - map_end)
        if learn:
            self._localise_along()
        self.log.eof_events.append({"t_s": round(t_s, 3), "run": self.run_index, "lap": self.run.lap,
                                    "travelled_m": round(travelled, 3),
                                    "expected_m": round(self.expected_run_m(), 3),
                                    "reason": reason, "source": source,
                                    "line_m": None if line_m is None else round(line_m, 3),
                                    "predicted": predicted, "measured": measured,
                                    **({} if late is None else {"late_far_line_m": round(late, 3)}),
                                    "map_agreement_m": (None if self.map_agreement() is None
                                                        else [round(v, 3) for v in self.map_agreement()]),
                                    "pose": [round(self.pose.x_m, 3), round(self.pose.y_m, 3)]})
        self.fire(Event.END_DETECTED, t_s, reason=reason, source=source)
        return DriveCommand(self.steer_deg, self.config.drive.eof_speed_mps,
                            cutter_on=self._cutter(self.config.eof.cut_during_overrun))

    # ------------------------------------------------------------------ END_OF_FIELD
    def _end_of_field(self, t_s: float, obs, frame_t_s: float | None) -> DriveCommand:
        cfg = self.config
        done_m = self.odo_m - self._eof_odo_m
        if done_m < cfg.eof.overrun_m:
            # The edge ends here: steer on the line held from the run, no new measurements.
            # The cue means no crop is left in front of the bar: the cutter stops (cutting
            # stubble would only count as cut twice).
            steer = self._steering(t_s, obs, frame_t_s, measure=False)
            return DriveCommand(steer, cfg.drive.eof_speed_mps, cutter_on=self._cutter(cfg.eof.cut_during_overrun))
        if self.run_index + 1 >= len(self.runs):
            self.fire(Event.FIELD_FINISHED, t_s, reason="last run finished")
            return STOP
        # When the cue fired the bar had cleared the end line by _eof_offset_m; the map
        # says where the line is too: the two are weighed by their uncertainties.
        end_ahead = self.vehicle.cutter_forward_m - self._eof_offset_m - done_m
        if self._eof_source != "vision":
            # No cue: the end line is where odometry expected it, not fire_offset behind the bar.
            end_ahead = self.vehicle.cutter_forward_m + (self._eof_expected_m - self.travelled_m) / self.odo_scale
        map_end = self._map_end_usable_m() if cfg.eof.map_end_turn else (
            self._map_end_m if self.map_trusted() else None)
        if map_end is not None:
            end_map = self.vehicle.cutter_forward_m + map_end - self.travelled_m
            if self._eof_source != "vision":
                end_ahead = end_map
            else:
                sig = self.map_sigma_m()
                agree = self.map_agreement()
                w_map = 0.0 if sig is None else 1.0 / sig ** 2
                w_cue = 1.0 / max(cfg.map.cue_sigma_m, 0.0 if agree is None else agree[1]) ** 2
                end_ahead = (w_cue * end_ahead + w_map * end_map) / (w_cue + w_map)
        psi0 = self.heading_offset_rad()
        m = self.planner.turn(self.run, self.runs[self.run_index + 1], end_ahead, psi0)
        self.edge.overlap_m = self.runs[self.run_index + 1].overlap_m  # the turn aligns on the next run's edge
        self._cue_band = self._cue_band_for(self.runs[self.run_index + 1])
        self._turn = _TurnExec(m, start_odo_m=self.odo_m, phase_t_s=t_s, segs=list(m.segments))
        self.log.turns.append({"t_s": round(t_s, 3), "run": self.run_index, "name": m.name,
                               "heading_offset_deg": round(math.degrees(psi0), 2),
                               "end_ahead_m": round(end_ahead, 3),
                               "inside": m.inside, "segments": [[round(s.steer_deg, 1), round(s.distance_m, 3)]
                                                                for s in m.segments]})
        self.fire(Event.RUN_FINISHED, t_s, turn=m.name)
        return DriveCommand(0.0, 0.0, cutter_on=False)

    def planned_edge(self) -> EdgeLine:
        """The current run's cut/uncut edge as planned, in the odometry frame (dead reckoning):
        followed when vision sees no edge."""
        r = self.run
        # The edge is the run's outer edge line, on the left of the bar.
        if r.side in ("south", "north"):
            x, y = r.start_xy[0], r.outer_edge
        else:
            x, y = r.outer_edge, r.start_xy[1]
        return EdgeLine(x, y, r.heading_rad)

    def heading_offset_rad(self) -> float:
        """Vehicle heading minus the run direction (+ CCW): from the edge line when it is known
        (the edge is parallel to the run), else from odometry."""
        lim = math.radians(self.config.turn.max_heading_offset_deg)
        if self.config.steering.controller == "edge" and self.edge.line is not None:
            _, rel = line_in_vehicle(self.edge.line, self.pose)
            # A long straight run leaves the vehicle nearly parallel to the edge: a large value
            # is a bad last measurement (the edge ends at the field end), not the vehicle.
            if abs(rel) <= lim:
                return -rel
        # Odometry heading against the planned run direction.
        d = (self.pose.heading_rad - self.run.heading_rad + math.pi) % (2 * math.pi) - math.pi
        return d if abs(d) <= lim else math.copysign(lim, d)

    # ------------------------------------------------------------------ TURN_RIGHT
    def _turning(self, t_s: float, obs=None, frame_t_s: float | None = None) -> DriveCommand:
        tx = self._turn
        assert tx is not None
        segs = tx.segs
        while tx.index < len(segs):
            seg = segs[tx.index]
            if tx.phase == "steer":
                measured = self._last_odo_steer()
                tol = self.config.turn.steer_tolerance_deg
                if measured is None or abs(measured - seg.steer_deg) <= tol or t_s - tx.phase_t_s > 3.0:
                    tx.phase = "drive"
                    tx.start_odo_m = self.odo_m
                    tx.start_heading_rad = self.pose.heading_rad
                    tx.phase_t_s = t_s
                else:
                    return DriveCommand(seg.steer_deg, 0.0, cutter_on=False)
            remaining = abs(seg.distance_m) * self.odo_scale - (self.odo_m - tx.start_odo_m)
            g = self.config.gyro
            if g.turn_by_heading and seg.steer_deg != 0.0 and self.gyro_active(t_s):
                # An arc ends on the heading change the gyroscope measures: the wheels over-read
                # under slip, so by their distance a 90 deg turn at 10 % slip turns ~8 deg short
                # (less what the learnt scale restores). Its wheel distance to go is the heading
                # to go over the arc's curvature (ground metres, times the wheels' scale), never
                # beyond turn_overrun times the arc's own.
                k = abs(math.tan(math.radians(seg.steer_deg))) / self.vehicle.wheelbase_m
                target = math.copysign(k * abs(seg.distance_m), seg.steer_deg * seg.distance_m)
                left = (target - (self.pose.heading_rad - tx.start_heading_rad)) * math.copysign(1.0, target)
                cap = g.turn_overrun * abs(seg.distance_m) * self.odo_scale - (self.odo_m - tx.start_odo_m)
                remaining = min(left / k * self.odo_scale, cap)
            v_max = self.config.drive.turn_speed_mps
            a = self.vehicle.max_accel_mps2
            # Stop on the mark: a stop command acts after the actuator delay, so send it
            # that much early, and slow down on the way so braking adds little.
            v_now = abs(self._last_cmd.speed_mps)
            if remaining <= max(0.003, v_now * self.vehicle.delay_s):
                tx.index += 1
                tx.phase = "steer"
                tx.phase_t_s = t_s
                continue
            v = min(v_max, max(0.05, 0.7 * math.sqrt(2.0 * a * remaining)))
            sign = 1.0 if seg.distance_m > 0 else -1.0
            return DriveCommand(seg.steer_deg, sign * v, cutter_on=seg.cutter_on)
        if self._align(tx, t_s, obs, frame_t_s):
            return DriveCommand(self._last_cmd.steering_deg, 0.0, cutter_on=False)
        self._turn = None
        if self.log.turns:
            self.log.turns[-1]["aligns"] = tx.aligns
            self.log.turns[-1]["shifts"] = tx.shifts
            self.log.turns[-1]["shifts_refused"] = tx.refused
            self.log.turns[-1]["final_edge_angle_deg"] = round(tx.final[0], 2) if tx.final else None
            self.log.turns[-1]["final_bar_error_m"] = round(tx.final[1], 3) if tx.final else None
            self.log.turns[-1]["gyro_bias_dps"] = round(self.gyro_bias_dps, 4) if self.gyro_active(t_s) else None
            self.log.turns[-1]["odometry_end"] = [round(self.pose.x_m, 4), round(self.pose.y_m, 4),
                                                  round(self.pose.heading_rad, 5)]
        self.run_index += 1
        self._begin_run(t_s)
        if (tx.final is not None and self.config.steering.controller == "edge" and self.config.turn.reanchor
                and self.slip_detected() and not self.map_trusted()):
            # Slip: move the odometry pose onto the edge seen at the stop (sideways, and the
            # heading after a heading correction); the cut map keeps its frame (`_map_T`).
            d = self._reanchor(tx, t_s)
            if self.log.turns:
                self.log.turns[-1]["reanchor_m"] = round(d, 3)
        elif (tx.aligns and tx.angles and self.config.steering.controller == "edge"
              and (self.config.gyro.reanchor_heading or not self.gyro_active(t_s))):
            a_last = tx.final[0] if tx.final is not None else tx.angles[-1]
            # The turn was off (slip): re-anchor the odometry heading on the new run's edge, as
            # the fallback edge is only as good as it. The edge's direction is the cut map's
            # (the earlier lap's cut line, in this odometry frame) or else the plan's; the map
            # holds it exactly when odometry was right, so only a disagreement larger than
            # vision's own angle noise moves the heading (a rotated frame would tilt every
            # edge and end line the map holds).
            m = self._map_edge_line() if self.map_trusted() else None
            h = self.pose.heading_rad
            if m is None:
                h = self.run.heading_rad - math.radians(a_last)
            else:
                d = line_in_vehicle(m, self.pose)[1] - math.radians(a_last)
                if abs(math.degrees(d)) >= self.config.turn.align_agree_deg:
                    h = h + d
            self.pose = Pose2D(self.pose.x_m, self.pose.y_m, h)
            self._history.clear()
            self._history.append((t_s, self.pose))
        if tx.final is not None and self.config.steering.controller == "edge":
            d = self._snap_to_seen_edge(tx.final)
            if d and self.log.turns:
                self.log.turns[-1]["frame_snap_m"] = round(d, 3)
        # The run starts ``margin`` behind the crop edge: count that as travelled already 0.
        self.fire(Event.TURN_DONE, t_s)
        return DriveCommand(0.0, 0.0, cutter_on=True)

    def _snap_to_seen_edge(self, final: tuple[float, float]) -> float:
        """After a turn whose stop saw the new run's edge near the bar's target (two agreeing
        frames, ``final`` = (edge angle deg, bar error m)): where the planned edge lies farther
        than ``localise.turn_snap_min_m`` (and ``max_offset_m``, beyond which `_localise_lateral`
        never corrects) from that edge, move the frame sideways by the whole difference, up to
        ``localise.turn_snap_max_m``. The turn is placed from the end line the cue measured, so
        it puts the vehicle right on the ground even when the frame's along-run error at the
        run's end was beyond ``along_max_m`` -- which after the turn is a sideways error: at 10 %
        slip the frame began runs 1.4 m beside the plan, and when the edge was lost for 1.5 s the
        planned-edge fallback drove the bar 1.6 m into the crop for the rest of the run. Returns
        the move (m, + = the seen edge left of the planned one), 0 when none."""
        lc = self.config.localise
        a_deg, err = final
        if not lc.enabled or lc.turn_snap_max_m <= 0 or abs(err) > self.config.turn.align_max_offset_m:
            return 0.0
        xb = self.vehicle.cutter_forward_m
        y, rel = line_in_vehicle(self.planned_edge(), self.pose)
        d = (self.edge.target_offset_m + err) - (y + xb * math.tan(rel))
        if not (max(lc.max_offset_m, lc.turn_snap_min_m) < abs(d) <= lc.turn_snap_max_m):
            return 0.0
        h = self.run.heading_rad
        bar = cutter_segment(self.vehicle, self.pose).mean(axis=0)
        self._move_frame(0.0, (float(bar[0]), float(bar[1])), (d * math.sin(h), -d * math.cos(h)))
        self._loc_lat.append(d)
        return d

    def _reanchor(self, tx: _TurnExec, t_s: float) -> float:
        """Put the odometry pose where the new run's edge (two agreeing frames at the stop)
        says it is, so that the planned-edge fallback of the run lies on the real edge: the
        lateral position always, the heading after a heading correction (the edge is parallel
        to the run; a stationary angle is otherwise not trusted over odometry: near the corner
        it is off by a few degrees, which over a run is decimetres). Returns the sideways move
        of the pose, metres (+ left)."""
        a_deg, err = tx.final
        pose, d = self._anchored_pose(a_deg, err, bool(tx.aligns), self.run)
        self._move_odometry_frame(pose)
        self._history.clear()
        self._history.append((t_s, self.pose))
        return d

    def _anchored_pose(self, angle_deg: float, err_m: float, heading: bool, run) -> tuple[Pose2D, float]:
        """The odometry pose moved sideways (and turned, if ``heading``) so that ``run``'s
        planned edge lies where the edge is seen (``angle_deg``, bar error ``err_m``); also
        returns the sideways move, metres (+ left)."""
        pose = self.pose
        if heading:
            pose = Pose2D(pose.x_m, pose.y_m, run.heading_rad - math.radians(angle_deg))
        if run.side in ("south", "north"):
            planned = EdgeLine(run.start_xy[0], run.outer_edge, run.heading_rad)
        else:
            planned = EdgeLine(run.outer_edge, run.start_xy[1], run.heading_rad)
        y, rel = line_in_vehicle(planned, pose)
        yb_planned = y + self.vehicle.cutter_forward_m * math.tan(rel)
        # Moving the pose left by d moves every line d to the right in the vehicle frame.
        d = yb_planned - (self.edge.target_offset_m + err_m)
        c, s_ = math.cos(pose.heading_rad), math.sin(pose.heading_rad)
        return Pose2D(pose.x_m - s_ * d, pose.y_m + c * d, pose.heading_rad), d

    def _plan_shift(self, angle_deg: float, err_m: float) -> Manoeuvre | None:
        """The sideways re-placement for an edge seen at ``angle_deg`` with the bar ``err_m``
        beside its line (+ = edge to the left), or None when none fits inside field + gap.

        Target: parallel to the edge, the bar's target point on it, the bar as far along the
        edge as now (its distance to the crop front unchanged). The learnt crab angle moves the
        vehicle sideways on the way (forward and back alike): aim that much short. Where the
        whole shift does not fit (the first lap's turns end near the boundary), part of it."""
        xb = self.vehicle.cutter_forward_m
        tgt = self.edge.target_offset_m
        r = math.radians(angle_deg)
        ux, uy = math.cos(r), math.sin(r)
        # Where the vehicle is, for the boundary check: dead reckoning corrected sideways by the
        # edge just seen (the edge is where the plan put it, within the previous lap's error).
        here, _ = self._anchored_pose(angle_deg, err_m, False, self.runs[self.run_index + 1])
        allowed = self.planner.allowed_in_frame(here, self.config.turn.shift_clearance_m)
        crab = math.tan(self.edge.crab_rad) if self.config.edge.crab_odometry and self.edge.crab_active else 0.0
        for frac in (1.0, 0.7, 0.4):
            e = err_m * frac
            s0 = -e * uy  # along-edge coordinate of the bar's target point
            bx, by = xb + s0 * ux, tgt + e + s0 * uy
            goal = Pose2D(bx - (ux * xb - uy * tgt), by - (uy * xb + ux * tgt), r)
            m = self.planner.shift(goal, allowed)
            for _ in range(2):
                if m is None or not crab:
                    break
                drift = crab * sum(abs(sg.distance_m) for sg in m.segments)
                m = self.planner.shift(Pose2D(goal.x_m, goal.y_m - drift, goal.heading_rad), allowed)
            if m is not None and m.inside:
                return m
        return None

    def _align(self, tx: _TurnExec, t_s: float, obs, frame_t_s: float | None) -> bool:
        """Close the turn on vision: once stopped, read the new run's edge (angle, and the bar's
        lateral error) on fresh frames; when two agree, correct what is off and look again:

        * the bar beside its line by ``shift_min_m`` .. ``shift_max_m``: a sideways
          re-placement (`RectSpiralPlanner.shift`: reverse S + straight, also making the
          vehicle parallel to the edge), if its footprint stays inside field + gap;
        * else the heading off by more than ``align_min_deg``: a forward and a reverse arc at
          full lock (each turns half the error, same sense, little displacement).

        Returns True while the turn is not finished."""
        c = self.config.turn
        if (c.align_iterations <= 0 and c.shift_iterations <= 0) or self.config.steering.controller != "edge":
            return False
        if tx.wait_t_s is None:
            tx.wait_t_s = t_s
            tx.angles = []
            tx.offsets = []
        if t_s - tx.wait_t_s > c.align_wait_s:
            return False
        settle = tx.wait_t_s + self.vehicle.delay_s + 0.2
        xb = self.vehicle.cutter_forward_m
        if obs is not None and (frame_t_s if frame_t_s is not None else t_s) >= settle:
            # (not the far crop-top reading: it let stop frames of a corner's stand pass the
            # offset gate below, and the heading was re-anchored on their angle)
            off, a = self.edge_measurement(obs, far=False)
            if (a is not None and off is not None and math.isfinite(a) and math.isfinite(off)
                    and abs(a) <= c.align_max_deg):
                # The turn put the bar near its target: an edge far from it is something else
                # (the corner, straw), and acting on it would move the vehicle wrong.
                y, rel = line_in_vehicle(edge_to_odom(self.pose, off, a, self.camera.forward_m,
                                                      self.camera.left_m), self.pose)
                err = y + xb * math.tan(rel) - self.edge.target_offset_m
                ok = abs(err) <= max(c.align_max_offset_m, c.shift_max_m if c.shift_iterations > 0 else 0.0)
                if ok and self.map_trusted():
                    # The map knows the new run's edge: an angle it does not confirm is a
                    # corner or straw (acting on it would turn the vehicle and odometry wrong).
                    m = self._map_edge_line()
                    if m is not None:
                        ok = abs(float(a) - math.degrees(line_in_vehicle(m, self.pose)[1])) <= c.align_agree_deg
                if ok:
                    tx.angles.append(float(a))
                    tx.offsets.append(float(err))
        if len(tx.angles) < 2:
            return True
        a1, a2 = tx.angles[-2], tx.angles[-1]
        if abs(a1 - a2) > c.align_agree_deg:
            return True  # disagreeing frames: keep reading until the wait runs out
        ang = 0.5 * (a1 + a2)
        err = 0.5 * (tx.offsets[-2] + tx.offsets[-1])
        # The offsets must agree too for the sideways move and the re-anchoring (vision's offsets
        # at a corner scatter more than its angles); the heading correction needs the angles only.
        offsets_agree = abs(tx.offsets[-2] - tx.offsets[-1]) <= c.align_agree_m
        if offsets_agree:
            tx.final = (ang, err)
        if (offsets_agree and c.shift_min_m <= abs(err) <= c.shift_max_m and tx.shifts < c.shift_iterations
                and self.slip_detected()):
            # Target: parallel to the edge, the bar's target point on it, the bar as far along
            # the edge as now (its distance to the crop front unchanged).
            m = self._plan_shift(ang, err)
            if m is not None:
                tx.segs.extend(m.segments)
                tx.shifts += 1
                tx.wait_t_s = None
                return True
            tx.refused += 1
        if (abs(ang) >= c.align_min_deg and tx.aligns < c.align_iterations
                and abs(err) <= c.align_max_offset_m):
            # Forward with the wheel to the side of the error, reverse with the other: both arcs
            # rotate the vehicle the same way, and the net displacement is small.
            lock = self.vehicle.max_steer_deg
            radius = self.vehicle.wheelbase_m / math.tan(math.radians(lock))
            d = radius * abs(math.radians(ang)) / 2.0
            s = 1.0 if ang > 0 else -1.0
            tx.segs.extend([Segment(s * lock, d, False), Segment(-s * lock, -d, False)])
            tx.aligns += 1
            tx.wait_t_s = None
            return True
        return False

    @property
    def wants_frames(self) -> bool:
        """Whether camera frames are needed now (always, except while driving a turn's
        segments open loop: a caller may skip rendering or vision then)."""
        tx = self._turn
        if self.state is not NavState.TURN_RIGHT or tx is None:
            return self.state in (NavState.START, NavState.FOLLOW, NavState.END_OF_FIELD)
        return tx.index >= len(tx.segs)

    def _last_odo_steer(self) -> float | None:
        return self._odo_steer
