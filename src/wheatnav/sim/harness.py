"""Closed-loop simulation: camera frame -> vision -> navigator -> drive command -> vehicle -> cut.

The simulator implements the same interfaces as the real robot (`wheatnav.interfaces`):
`SimCamera` is a `CameraSource` that renders the world from the vehicle's pose, and
`SimVehicleActuator` is an `Actuator` that drives the `Vehicle` model and harvests the crop
under its cutter bar (`World.cut`). A simulated phone GPS (error 1-5 m, seeded) feeds the
GPS/odometry filter of `wheatnav.gps.fusion` for the geofence. A simulated phone gyroscope
(`wheatnav.sim.gyro.SimGyro`, scenario ``[gyro]``, on by default) measures each step's turn and
goes to the navigator as ``yaw_rate`` (a `YawRateSource`, as the phone on the robot).

`GroundTruthObserver` derives an observation straight from the world raster (no rendering):
for fast tests and development only; the demo and the matrix use rendered frames and the
real vision pipeline.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from shapely import prepared
from shapely.geometry import MultiPoint, Point, Polygon

from wheatnav.camera.digest import frame_digest
from wheatnav.camera.model import CameraModel, Pose2D
from wheatnav.interfaces import STOP, ActuatorState, DriveCommand, Frame, Odometry
from wheatnav.nav.config import NavConfig, load_nav_config
from wheatnav.nav.cutmap import corridor_end
from wheatnav.nav.navigator import Navigator, NavState
from wheatnav.nav.planner import RectSpiralPlanner, Run
from wheatnav.sim.gyro import GyroParams, SimGyro
from wheatnav.sim.vehicle import (
    Vehicle,
    VehicleParams,
    cutter_segment,
    footprint,
    local_to_world,
)

NEIGHBOUR_CLASS = 7  # wheatnav.sim.world.NEIGHBOUR_CROP


def _section_get(section: Any, name: str, default: Any) -> Any:
    try:
        return getattr(section, name)
    except AttributeError:
        return default


def vehicle_params_from_scenario(scn) -> VehicleParams:
    """`VehicleParams` from the scenario's [vehicle] section (missing keys: model defaults)."""
    sec = scn.vehicle
    d = VehicleParams()
    kw = {}
    for name in ("wheelbase_m", "max_steer_deg", "max_steer_rate_dps", "max_speed_mps",
                 "max_accel_mps2", "delay_s", "slip", "cutter_width_m", "cutter_forward_m",
                 "cutter_left_m", "length_m", "width_m"):
        kw[name] = float(_section_get(sec, name, getattr(d, name)))
    kw["rear_overhang_m"] = float(_section_get(sec, "rear_m", d.rear_overhang_m))
    return VehicleParams(**kw)


# ---------------------------------------------------------------------------- actuator
class SimVehicleActuator:
    """`Actuator` driving the simulated `Vehicle`; the cutter harvests via ``world.cut``.

    Parameters
    ----------
    vehicle : Vehicle
    world : World or None
        Harvested when the cutter runs and the vehicle moves forward.
    connected : bool
        False simulates a missing link (state NOT_CONNECTED, commands ignored).
    """

    def __init__(self, vehicle: Vehicle, world=None, connected: bool = True) -> None:
        self.vehicle = vehicle
        self.world = world
        self.connected = connected
        self._state = ActuatorState.READY if connected else ActuatorState.NOT_CONNECTED
        self.area_cut_m2 = 0.0
        self.area_recut_m2 = 0.0
        self._watchdog_at: float | None = None

    def lose_link(self, watchdog_s: float) -> None:
        """Injected fault: the link to the motor controller is gone from now on (state
        NOT_CONNECTED, commands and odometry lost); the firmware's command watchdog stops the
        motors and the cutter ``watchdog_s`` after the last command it received."""
        self.connected = False
        self._state = ActuatorState.NOT_CONNECTED
        self._watchdog_at = self.vehicle.state.t_s + watchdog_s

    def send(self, command: DriveCommand) -> None:
        if not self.connected:
            return
        if command.stop:
            self._state = ActuatorState.STOPPED
        elif self._state is ActuatorState.STOPPED:
            self._state = ActuatorState.READY
        self.vehicle.command(command)

    def state(self) -> ActuatorState:
        return self._state

    def odometry(self) -> Odometry | None:
        return self.vehicle.odometry() if self.connected else None

    def close(self) -> None:
        if self.connected:
            self.vehicle.command(DriveCommand(0.0, 0.0, cutter_on=False, stop=True))
        self._state = ActuatorState.NOT_CONNECTED

    def step(self, dt: float) -> None:
        """Advance the vehicle by ``dt`` seconds and harvest what the bar swept."""
        if self._watchdog_at is not None and self.vehicle.state.t_s + 1e-9 >= self._watchdog_at:
            self.vehicle.command(DriveCommand(0.0, 0.0, cutter_on=False, stop=True))
            self._watchdog_at = None
        before = self.vehicle.pose
        cutting = self.vehicle.cutter_on
        self.vehicle.step(dt)
        after = self.vehicle.pose
        if self.world is not None and cutting and self.vehicle.state.speed_mps > 0:
            a = cutter_segment(self.vehicle.params, before)
            b = cutter_segment(self.vehicle.params, after)
            quad = Polygon([a[0], a[1], b[1], b[0]])
            if quad.is_valid and quad.area > 1e-6:
                res = self.world.cut(quad)
                self.area_cut_m2 += res.area_cut_m2
                self.area_recut_m2 += res.area_recut_m2


# ---------------------------------------------------------------------------- camera
class SimCamera:
    """`CameraSource` rendering the world from the vehicle's current pose.

    Parameters
    ----------
    renderer : wheatnav.sim.render.Renderer
    vehicle : Vehicle
    camera : CameraModel
    clock : callable returning the simulation time, seconds
    stall_at_s, frozen_at_s : float or None
        Injected faults: from this time on no frame (`read` returns None), or the last frame
        re-delivered bit-identical with a fresh time stamp.
    """

    def __init__(self, renderer, vehicle: Vehicle, camera: CameraModel, clock: Callable[[], float],
                 stall_at_s: float | None = None, frozen_at_s: float | None = None) -> None:
        self.renderer = renderer
        self.vehicle = vehicle
        self.camera = camera
        self.clock = clock
        self.frame_index = 0
        self.last_result = None
        self.stall_at_s = stall_at_s
        self.frozen_at_s = frozen_at_s

    def read(self) -> Frame | None:
        t = self.clock()
        if self.stall_at_s is not None and t + 1e-9 >= self.stall_at_s:
            return None
        if self.frozen_at_s is not None and t + 1e-9 >= self.frozen_at_s and self.last_result is not None:
            return Frame(self.last_result.image, t)
        res = self.renderer.render(self.vehicle.pose, self.camera, speed_mps=self.vehicle.state.speed_mps,
                                   frame_index=self.frame_index)
        self.frame_index += 1
        self.last_result = res
        return Frame(res.image, self.clock())


# ---------------------------------------------------------------------------- GPS
class SimGps:
    """Phone-grade GPS in field metres: a slowly wandering bias plus white noise.

    ``error_m`` is the 95 % horizontal error; fixes come at ``rate_hz``.
    """

    def __init__(self, error_m: float, rate_hz: float = 1.0, seed: int = 0, tau_s: float = 60.0) -> None:
        if not (0.0 < error_m <= 50.0):
            raise ValueError(f"gps error_m={error_m!r}: must be in (0, 50] m")
        self.error_m = float(error_m)
        self.period = 1.0 / rate_hz
        self.rng = np.random.default_rng([seed, 0x695])
        # 95 % of a 2-D Gaussian lies within 2.45 sigma.
        self.sigma = self.error_m / 2.45
        self.bias = self.rng.normal(0.0, self.sigma * 0.8, 2)
        self.tau = tau_s
        self._next_t = 0.0

    def fix(self, t_s: float, x_m: float, y_m: float) -> tuple[float, float] | None:
        """A fix when one is due at ``t_s`` (else None) for the true position ``(x_m, y_m)``."""
        if t_s + 1e-9 < self._next_t:
            return None
        self._next_t = t_s + self.period
        a = math.exp(-self.period / self.tau)
        self.bias = a * self.bias + math.sqrt(1 - a * a) * self.rng.normal(0.0, self.sigma * 0.8, 2)
        e = self.bias + self.rng.normal(0.0, self.sigma * 0.6, 2)
        return float(x_m + e[0]), float(y_m + e[1])


# ---------------------------------------------------------------------------- ground truth
@dataclass(frozen=True)
class TruthObservation:
    """CropObservation-like values computed from the world raster (see `GroundTruthObserver`)."""

    crop_seen: bool
    crop_fraction: float
    steering_error: float
    centroid_x: float | None
    apparent_height_px: float | None
    crop_distance_m: float | None
    edge_offset_m: float | None
    edge_angle_deg: float | None
    end_of_field: bool


class _Raster:
    """Fast point lookups on the world raster (standing own crop, neighbour crop, cut counts)."""

    def __init__(self, world) -> None:
        self.world = world
        self.geo = world.geometry

    def _idx(self, x, y):
        r, c = self.geo.world_to_grid(x, y)
        ok = (r >= 0) & (r < self.geo.rows) & (c >= 0) & (c < self.geo.cols)
        return np.clip(r, 0, self.geo.rows - 1), np.clip(c, 0, self.geo.cols - 1), ok

    def standing(self, x, y) -> np.ndarray:
        r, c, ok = self._idx(x, y)
        return self.world.standing[r, c] & ok

    def uncut(self, x, y) -> np.ndarray:
        """Field cells never cut (ripe crop, unripe plants, weeds inside the field)."""
        r, c, ok = self._idx(x, y)
        return self.world.infield[r, c] & (self.world.cut_count[r, c] == 0) & ok

    def ripe(self, x, y) -> np.ndarray:
        """Own standing crop or neighbouring standing wheat."""
        r, c, ok = self._idx(x, y)
        return (self.world.standing[r, c] | (self.world.cls[r, c] == NEIGHBOUR_CLASS)) & ok


def edge_scan(raster: _Raster, pose: Pose2D, forward_m: np.ndarray, lat_from: float, lat_to: float,
              step_m: float = 0.01, run: int = 3) -> np.ndarray:
    """Lateral position (vehicle frame, + left) of the cut/uncut edge: the first never-cut field
    cell met scanning from ``lat_from`` towards ``lat_to`` at each forward distance; NaN where none.

    A run of ``run`` consecutive samples marks the edge. The edge of the uncut field (not of the
    ripe crop) is the cutter bar's reference: weeds or an unripe patch at the edge of the stand
    are still to be cut.
    """
    lats = np.arange(lat_from, lat_to, -step_m if lat_to < lat_from else step_m)
    F, La = np.meshgrid(np.asarray(forward_m, float), lats, indexing="ij")
    x, y = local_to_world(pose, F, La)
    st = raster.uncut(x, y).astype(np.int8)
    if run > 1:
        k = np.ones(run, dtype=np.int8)
        conv = np.stack([np.convolve(row, k, mode="full")[run - 1:] for row in st])
        hit = conv >= run
    else:
        hit = st > 0
    out = np.full(F.shape[0], np.nan)
    any_hit = hit.any(axis=1)
    first = np.argmax(hit, axis=1)
    out[any_hit] = lats[first[any_hit]]
    return out


class GroundTruthObserver:
    """Observation from world geometry (development and fast tests; not the demo path).

    Parameters
    ----------
    world : World
    camera : CameraModel
    noise_m, noise_deg : float
        1-sigma noise added to the edge offset and angle.
    seed : int
    """

    def __init__(self, world, camera: CameraModel, noise_m: float = 0.01, noise_deg: float = 0.5,
                 seed: int = 0, ahead_lateral_m: float = 0.0) -> None:
        self.ahead_lateral_m = ahead_lateral_m
        self.raster = _Raster(world)
        self.camera = camera
        self.crop_h = float(world.scenario.crop.height_min_m + world.scenario.crop.height_max_m) / 2.0
        self.noise_m = noise_m
        self.noise_deg = noise_deg
        self.rng = np.random.default_rng([seed, 0x7E])
        rows = np.array([camera.height - 1.0])
        cols = np.array([(camera.width - 1) / 2.0])
        gx, _ = camera.pixel_to_ground(rows, cols)
        self.d_bottom = float(gx[0] - camera.forward_m)

    def observe(self, pose: Pose2D) -> TruthObservation:
        cam = self.camera
        ahead = np.arange(0.0, 12.0, 0.02)
        lat = np.linspace(-0.15, 0.15, 5) + self.ahead_lateral_m
        F, La = np.meshgrid(cam.forward_m + ahead, cam.left_m + lat, indexing="ij")
        x, y = local_to_world(pose, F, La)
        ripe = self.raster.ripe(x, y).mean(axis=1) >= 0.5
        if ripe.any():
            d_near = float(ahead[np.argmax(ripe)])
            # The foot of crop nearer than the image bottom is hidden: the bottom row shows it.
            dist = max(d_near, self.d_bottom) if d_near < self.d_bottom + 0.05 else d_near
            height = float(cam.apparent_height_px(self.crop_h, max(dist, 0.3)))
        else:
            dist, height = None, None
        own = self.raster.standing(x, y).mean(axis=1) >= 0.5
        # Like vision: the edge seen in the lower image, from just above the bottom row.
        fwd = cam.forward_m + self.d_bottom + np.array([0.15, 0.5, 0.85, 1.2, 1.55])
        lats = edge_scan(self.raster, pose, fwd, 2.5, -1.5)
        ok = np.isfinite(lats)
        off = ang = None
        if ok.sum() >= 3:
            b, a = np.polyfit(fwd[ok] - cam.forward_m, lats[ok] - cam.left_m, 1)
            off = float(a + self.rng.normal(0, self.noise_m))
            ang = float(math.degrees(math.atan(b)) + self.rng.normal(0, self.noise_deg))
        seen = bool(own.any() or ok.any())
        end = bool(own.any() and not own[int(1.5 / 0.02):].any())
        return TruthObservation(seen, float(own.mean()), 0.0, None, height, dist, off, ang, end)


# ---------------------------------------------------------------------------- simulation
@dataclass
class SimResult:
    """Everything a report needs from one closed-loop run."""

    metrics: dict[str, Any]
    log: dict[str, np.ndarray]
    nav: Navigator
    world: Any
    initial_standing: np.ndarray
    field_mask: np.ndarray
    eof_figures: list[dict[str, Any]] = field(default_factory=list)
    scenario: Any = None


def _run_end_truth(raster: _Raster, planner_run: Run, pose: Pose2D, vp: VehicleParams) -> float | None:
    """Along-track coordinate (world, along the run heading) of the last own standing crop in the
    bar corridor ahead, metres; None if there is none."""
    h = planner_run.heading_rad
    ux, uy = math.cos(h), math.sin(h)
    bar = cutter_segment(vp, pose).mean(axis=0)
    # The block of crop ahead (gaps < 0.5 m bridged): a sliver left beyond an earlier lap's
    # strip is not where this run's crop ends.
    d = corridor_end(raster.uncut, (float(bar[0]), float(bar[1])), h, 0.3 * vp.cutter_width_m,
                     planner_run.length_m + 6.0)
    if d is None:
        return None
    return float(bar[0] * ux + bar[1] * uy + d)


def truth_frame_digest(obs, frame_no: int) -> int:
    """The frozen-camera check's digest of a ground-truth "frame" (there is no image).

    A live sensor's bytes change on every frame; the observation alone repeats whenever nothing
    is in view (no crop, no edge: all None), which the check took for a hung camera and stopped
    the run. So the frame's number stands for its content; the injected frozen fault repeats
    the last digest instead.

    Parameters
    ----------
    obs : TruthObservation
        The truth observer's observation (hashable).
    frame_no : int
        The frame's running number.

    Returns
    -------
    int
        A 64-bit digest.
    """
    return hash((obs, int(frame_no))) & 0xFFFFFFFFFFFFFFFF


def simulate(scenario, *, nav_config: NavConfig | None = None, observer: str = "vision",
             profile=None, progress: Callable[[float, str], None] | None = None,
             max_sim_s: float | None = None, fps: float | None = None, stop_after_runs: int | None = None,
             field_size: tuple[float, float] | None = None, seed_offset: int = 0) -> SimResult:
    """Run the closed loop on a scenario until the navigator is DONE or STOPPED.

    Parameters
    ----------
    scenario : Scenario
    nav_config : NavConfig, optional
        Default: the packaged profile (``nav_default.toml``) with the scenario's [nav] keys.
    observer : {"vision", "truth"}
        "vision": rendered frames through `wheatnav.vision.observe` (the real pipeline);
        "truth": `GroundTruthObserver` (tests, development).
    profile : wheatnav.vision.Profile, optional
        Vision profile (default: the packaged default profile).
    progress : callable(fraction, text), optional
    max_sim_s : float, optional
        Simulated time limit (default: scenario nav.max_sim_s or 3600 s).
    fps : float, optional
        Camera frame rate (default: scenario nav.fps).
    stop_after_runs : int, optional
        End after this many runs (short tests).
    """
    from wheatnav.gps.fusion import FusionParams, PositionFilter
    from wheatnav.sim.world import World

    wall0 = time.perf_counter()
    scn = scenario
    navsec = scn.nav
    if nav_config is None:
        path = _section_get(navsec, "config", "") or None
        nav_config = load_nav_config(path)
        ctrl = _section_get(navsec, "controller", None)
        if ctrl:
            nav_config = nav_config.with_values({"steering.controller": ctrl})
    if observer == "truth":
        # The truth observer reports the stand's foot line, never the crop's top as a camera
        # looking down on the stand does: nothing for the navigator to undo.
        nav_config = nav_config.with_values({"edge.crop_height_m": 0.0})
    fps = float(fps or _section_get(navsec, "fps", 6.0))
    control_hz = float(_section_get(navsec, "control_hz", 20.0))
    max_sim_s = float(max_sim_s or _section_get(navsec, "max_sim_s", 3600.0))
    ct = nav_config.safety.camera_timeout_s
    if 0 < ct <= 1.0 / fps:
        raise ValueError(f"nav.fps = {fps:g} with safety.camera_timeout_s = {ct:g}: a frame every {1 / fps:g} s "
                         "looks like a stalled camera; raise the frame rate or the timeout")
    vp = vehicle_params_from_scenario(scn)
    world = World.from_scenario(scn)
    camera = scn.camera_model()
    fw = int(_section_get(navsec, "frame_width", 0)) or camera.width
    fh = int(_section_get(navsec, "frame_height", 0)) or camera.height
    if (fw, fh) != (camera.width, camera.height):
        camera = camera.scaled(fw, fh)
    L, W = (world.length_m, world.width_m) if field_size is None else field_size
    planner = RectSpiralPlanner(L, W, world.gap_m, vp, overlap_m=nav_config.drive.overlap_m,
                                margin_m=nav_config.turn.margin_m, clearance_m=nav_config.turn.clearance_m)
    # Refuse a field whose first-lap turns cannot stay inside field + gap: run anyway, every
    # lap-1 turn would leave it (boundary violations) and the runs after start off their lines.
    problem = planner.headland_problem()
    if problem is not None:
        raise ValueError(f"field.gap_m = {world.gap_m:g}: {problem}")
    nav = Navigator(planner, vp, nav_config, camera)
    vehicle = Vehicle(vp, planner.start_pose(), seed=int(scn.seed) + seed_offset)
    actuator = SimVehicleActuator(vehicle, world)
    raster = _Raster(world)
    initial_standing = world.standing.copy()
    field_mask = world.infield.copy() if hasattr(world, "infield") else initial_standing.copy()
    crop_area0 = float(world.crop_area_m2)

    gps_on = bool(_section_get(scn.gps, "enabled", True))
    gps = SimGps(float(_section_get(scn.gps, "error_m", 3.0)), float(_section_get(scn.gps, "rate_hz", 1.0)),
                 seed=int(scn.seed)) if gps_on else None
    fusion = PositionFilter(FusionParams(wheelbase_m=vp.wheelbase_m)) if gps_on else None
    gsec = getattr(scn, "gyro", None)
    gyro = SimGyro(GyroParams.from_section(gsec), seed=int(scn.seed)) if gsec is not None else None
    if gyro is not None and not gyro.params.enabled:
        gyro = None

    fsec = getattr(scn, "faults", None)

    def fault_time(name: str) -> float | None:
        v = float(_section_get(fsec, name, -1.0))
        return v if v >= 0 else None

    stall_at, frozen_at, lost_at = (fault_time(k) for k in ("camera_stall_at_s", "camera_frozen_at_s",
                                                              "actuator_lost_at_s"))
    watchdog_s = float(_section_get(fsec, "watchdog_s", 0.25))
    injected = {k: v for k, v in (("camera_stall", stall_at), ("camera_frozen", frozen_at),
                                  ("actuator_lost", lost_at)) if v is not None}
    fault_at = min(injected.values()) if injected else None
    ftrack = {"dist_m": 0.0, "last_active_t": None, "cutter_s": 0.0}
    sensor_noise = float(_section_get(scn.effects, "noise", 0.5)) > 0

    renderer = None
    vision_observe = None
    if observer == "vision":
        from wheatnav.sim.render import Renderer
        from wheatnav.vision import load_profile, observe

        renderer = Renderer(world, scn)
        profile = profile if profile is not None else load_profile(None)
        vision_observe = observe
        cam_src = SimCamera(renderer, vehicle, camera, clock=lambda: vehicle.state.t_s,
                            stall_at_s=stall_at, frozen_at_s=frozen_at)
    elif observer == "truth":
        truth_obs = GroundTruthObserver(world, camera, seed=int(scn.seed),
                                        ahead_lateral_m=vp.cutter_left_m - camera.left_m)
    else:
        raise ValueError(f"observer={observer!r}: must be 'vision' or 'truth'")

    import os

    debug_dir = os.environ.get("WHEATNAV_DEBUG_FRAMES")
    allowed = prepared.prep(planner.allowed)
    dt = 1.0 / control_hz
    frame_period = 1.0 / fps
    next_frame_t = 0.0
    t = 0.0
    rec: dict[str, list] = {k: [] for k in ("t", "x", "y", "heading", "state", "steer_cmd", "steer",
                                            "speed", "run")}
    lat_rec: dict[str, list] = {"t": [], "err_m": [], "est_m": [], "run": []}
    # Every FOLLOW frame's true lateral error with the distance into the run (run starts, ends).
    trace: dict[str, list] = {"t": [], "run": [], "travelled_m": [], "err_m": [], "est_m": []}
    violations = 0
    gps_err: list[float] = []
    fused_err: list[float] = []
    violation_log: list[dict[str, Any]] = []
    max_outside_m = 0.0
    inside_prev = True
    last_image = None
    last_obs = None
    eof_figures: list[dict[str, Any]] = []
    run_truth_end: dict[int, float | None] = {}
    eof_errors: list[float] = []
    eof_seen = 0
    false_eof = 0
    frames = 0
    last_digest = None
    total_expected = sum(r.length_m for r in planner.runs())
    cur_run = -1
    while t < max_sim_s:
        st = nav.state
        if nav.run_index != cur_run and st in (NavState.START, NavState.FOLLOW):
            cur_run = nav.run_index
            run_truth_end[cur_run] = _run_end_truth(raster, nav.run, vehicle.pose, vp)
        obs = None
        frame_t = None
        digest = None
        if (st in (NavState.START, NavState.FOLLOW, NavState.END_OF_FIELD) or nav.wants_frames) \
                and t + 1e-9 >= next_frame_t:
            next_frame_t = t + frame_period
            frames += 1
            if observer == "vision":
                frame = cam_src.read()
                if frame is not None:
                    last_image = frame.image
                    obs = vision_observe(frame.image, camera, profile)
                    frame_t = frame.t_s
                    # A noise-free rendered camera repeats its bytes whenever the vehicle stands
                    # still, which no real sensor does: no digest then (the frozen check is off).
                    digest = frame_digest(frame.image) if sensor_noise else None
                    if debug_dir and st is not NavState.START and (
                            os.environ.get("WHEATNAV_DEBUG_ALL") or nav.travelled_m > nav.expected_run_m() - 1.5):
                        _dump_frame(debug_dir, nav, frame.image, obs, t)
            elif stall_at is not None and t + 1e-9 >= stall_at:
                obs = None
            elif frozen_at is not None and t + 1e-9 >= frozen_at and last_obs is not None:
                obs, frame_t, digest = last_obs, t, last_digest  # the same "frame" again
            else:
                obs = truth_obs.observe(vehicle.pose)
                frame_t = t
                digest = truth_frame_digest(obs, frames)
            if obs is not None:
                last_obs, last_digest = obs, digest
            if st is NavState.FOLLOW:
                # Truth lateral error at the bar: smoothed edge just ahead of it.
                fwd = vp.cutter_forward_m + np.array([0.05, 0.15, 0.25, 0.35])
                lats = edge_scan(raster, vehicle.pose, fwd, vp.cutter_left_m + vp.cutter_width_m / 2 + 0.6,
                                 vp.cutter_left_m - vp.cutter_width_m / 2)
                end = run_truth_end.get(nav.run_index)
                h = nav.run.heading_rad
                bar = cutter_segment(vp, vehicle.pose).mean(axis=0)
                s_bar = bar[0] * math.cos(h) + bar[1] * math.sin(h)
                far_from_ends = (nav.travelled_m > 1.5 and end is not None and end - s_bar > 1.0)
                target = vp.cutter_left_m + vp.cutter_width_m / 2 - nav.run.overlap_m
                if np.isfinite(lats).sum() >= 3:
                    est = nav.edge.lateral_error_m(nav.pose) if nav_config.steering.controller == "edge" else None
                    trace["t"].append(t)
                    trace["run"].append(nav.run_index)
                    trace["travelled_m"].append(nav.travelled_m)
                    trace["err_m"].append(float(np.nanmedian(lats)) - target)
                    trace["est_m"].append(np.nan if est is None else est)
                if far_from_ends and np.isfinite(lats).sum() >= 3:
                    edge_lat = float(np.nanmedian(lats))
                    lat_rec["t"].append(t)
                    lat_rec["err_m"].append(edge_lat - target)
                    est = nav.edge.lateral_error_m(nav.pose) if nav_config.steering.controller == "edge" else None
                    lat_rec["est_m"].append(np.nan if est is None else est)
                    lat_rec["run"].append(nav.run_index)
        gps_xy = None
        if gps is not None:
            fx = gps.fix(t, vehicle.pose.x_m, vehicle.pose.y_m)
            odo = actuator.odometry()
            if odo is not None:
                fusion.set_odometry(odo.speed_mps, odo.steering_deg)
            fusion.predict(t)
            if fx is not None:
                fusion.update_gps(t, fx[0], fx[1], gps.sigma)
            est = fusion.estimate()
            if est is not None:
                fused_err.append(math.hypot(est.x_m - vehicle.pose.x_m, est.y_m - vehicle.pose.y_m))
            if fx is not None:
                # The geofence takes the raw fixes (it debounces them); the filter is logged.
                gps_xy = fx
                gps_err.append(math.hypot(fx[0] - vehicle.pose.x_m, fx[1] - vehicle.pose.y_m))
        if lost_at is not None and t + 1e-9 >= lost_at and actuator.connected:
            actuator.lose_link(watchdog_s)
        n_eof = len(nav.log.eof_events)
        cmd = nav.step(t, obs, frame_t, actuator.odometry(), actuator.state(), gps_xy, frame_digest=digest,
                       yaw_rate=gyro.read() if gyro is not None else None)
        if len(nav.log.eof_events) > n_eof:
            ev = nav.log.eof_events[-1]
            h = nav.run.heading_rad
            bar = cutter_segment(vp, vehicle.pose).mean(axis=0)
            s_bar = bar[0] * math.cos(h) + bar[1] * math.sin(h)
            end = run_truth_end.get(nav.run_index)
            err = None if end is None else s_bar - end
            ev["truth_error_m"] = None if err is None else round(err, 3)
            if err is not None:
                eof_errors.append(err)
                eof_seen += 1
            if ev["source"] == "vision" and err is not None and err < -0.5:
                false_eof += 1  # acted on a cue half a metre or more before the crop ended
            if observer == "vision" and last_image is not None and len(eof_figures) < 40:
                eof_figures.append(_vision_stages(vision_observe, last_image, camera, profile, ev))
        actuator.send(cmd)
        before = vehicle.pose
        actuator.step(dt)
        t += dt
        pose = vehicle.pose
        if gyro is not None:
            gyro.sense(t, pose.heading_rad - before.heading_rad, dt)
        if fault_at is not None:
            _track_fault(ftrack, fault_at, t, dt, before, vehicle)
        rec["t"].append(t)
        rec["x"].append(pose.x_m)
        rec["y"].append(pose.y_m)
        rec["heading"].append(pose.heading_rad)
        rec["state"].append(nav.state.value)
        rec["steer_cmd"].append(cmd.steering_deg)
        rec["steer"].append(vehicle.state.steer_deg)
        rec["speed"].append(vehicle.state.speed_mps)
        rec["run"].append(nav.run_index)
        bar = cutter_segment(vp, pose)
        shape = MultiPoint([*footprint(vp, pose).exterior.coords, *map(tuple, bar)]).convex_hull
        inside = allowed.contains(shape)
        if not inside:
            out = shape.difference(planner.allowed)
            # Depth of the excursion: how far the farthest outside point lies beyond the boundary.
            depth = max((planner.allowed.exterior.distance(Point(q)) for q in out.exterior.coords),
                        default=0.0) if isinstance(out, Polygon) and not out.is_empty else 0.0
            max_outside_m = max(max_outside_m, float(depth))
            if inside_prev:
                violations += 1
                violation_log.append({"t_s": round(t, 2), "state": nav.state.value, "run": nav.run_index,
                                      "pose": [round(pose.x_m, 2), round(pose.y_m, 2)]})
        inside_prev = inside
        if progress is not None and frames % 10 == 0 and obs is not None:
            done = sum(r.length_m for r in planner.runs()[: nav.run_index]) + max(0.0, nav.travelled_m)
            progress(min(done / total_expected, 1.0), f"run {nav.run_index + 1}/{len(planner.runs())}")
        if nav.state in (NavState.DONE, NavState.STOPPED):
            break
        if stop_after_runs is not None and nav.run_index >= stop_after_runs:
            break
    if fault_at is not None and t >= fault_at:
        # The navigator has stopped (or the time is up): the vehicle still brakes, the commands
        # (STOP) pass through the actuator delay. Simulate until it stands with the cutter off.
        t_end = t + 5.0
        while t < t_end and (abs(vehicle.state.speed_mps) > 1e-3 or vehicle.cutter_on):
            actuator.send(STOP)
            before = vehicle.pose
            actuator.step(dt)
            t += dt
            _track_fault(ftrack, fault_at, t, dt, before, vehicle)
    actuator.close()
    if progress is not None:
        progress(1.0, nav.state.value)
    metrics = _metrics(world, initial_standing, crop_area0, lat_rec, nav, eof_errors, false_eof,
                       violations, max_outside_m, t, time.perf_counter() - wall0, frames, last_obs)
    if fault_at is not None:
        stopped = [tr for tr in nav.log.transitions if tr["to"] == NavState.STOPPED.value]
        la = ftrack["last_active_t"]
        metrics["fault"] = {
            "injected": injected,
            "detected_after_s": round(stopped[0]["t_s"] - fault_at, 3) if stopped else None,
            "detected_as": stopped[0]["event"] if stopped else None,
            "stopped_after_s": (round(la - fault_at, 3) if la is not None else 0.0)
            if abs(vehicle.state.speed_mps) <= 1e-3 and not vehicle.cutter_on else None,
            "distance_after_m": round(ftrack["dist_m"], 3),
            "cutter_on_after_s": round(ftrack["cutter_s"], 3),
        }
    runs_arr = np.asarray(lat_rec["run"], int)
    errs_arr = np.asarray(lat_rec["err_m"], float)
    eof_by_run = {e["run"]: e.get("truth_error_m") for e in nav.log.eof_events}
    metrics["per_run"] = [
        {"run": r.index, "lap": r.lap, "side": r.side,
         "lateral_rms_cm": (round(float(np.sqrt(np.mean(errs_arr[runs_arr == r.index] ** 2))) * 100, 1)
                            if (runs_arr == r.index).any() else None),
         "end_error_m": eof_by_run.get(r.index)}
        for r in planner.runs()[: nav.run_index + 1]]
    metrics["gps_error_p95_m"] = round(float(np.percentile(gps_err, 95)), 2) if gps_err else None
    metrics["gps_fused_error_p95_m"] = round(float(np.percentile(fused_err, 95)), 2) if fused_err else None
    metrics["boundary_violation_events"] = violation_log[:20]
    log = {k: np.asarray(v) for k, v in rec.items()}
    log.update({f"lat_{k}": np.asarray(v) for k, v in lat_rec.items()})
    log.update({f"trace_{k}": np.asarray(v) for k, v in trace.items()})
    return SimResult(metrics, log, nav, world, initial_standing, field_mask, eof_figures, scn)


def _track_fault(track: dict[str, Any], fault_at: float, t: float, dt: float, before: Pose2D, vehicle) -> None:
    """Accumulate what the vehicle did after an injected fault: distance driven (rear axle, m),
    seconds with the cutter on, the last time it moved or cut."""
    if t - dt + 1e-9 < fault_at:
        return
    after = vehicle.pose
    track["dist_m"] += math.hypot(after.x_m - before.x_m, after.y_m - before.y_m)
    if vehicle.cutter_on:
        track["cutter_s"] += dt
    if abs(vehicle.state.speed_mps) > 1e-3 or vehicle.cutter_on:
        track["last_active_t"] = t


def _dump_frame(folder: str, nav, image, obs, t: float) -> None:
    """Development aid (WHEATNAV_DEBUG_FRAMES=DIR): frame | mask with the end-of-field cue."""
    from pathlib import Path

    import cv2

    m = cv2.cvtColor(obs.mask, cv2.COLOR_GRAY2BGR)
    d, h = nav.last_cue
    e = nav.edge.lateral_error_m(nav.pose)
    txt = (f"run {nav.run_index} trav {nav.travelled_m:.2f}/{nav.expected_run_m():.2f} cue d={d} h={h} "
           f"edge {getattr(obs, 'edge_offset_m', None)} {getattr(obs, 'edge_angle_deg', None)} est {e}")
    img = np.concatenate([image, m], axis=1)
    cv2.putText(img, txt[:90], (4, 12), cv2.FONT_HERSHEY_SIMPLEX, 0.3, (0, 0, 255), 1)
    cv2.putText(img, txt[90:180], (4, 24), cv2.FONT_HERSHEY_SIMPLEX, 0.3, (0, 0, 255), 1)
    Path(folder).mkdir(parents=True, exist_ok=True)
    cv2.imwrite(str(Path(folder) / f"r{nav.run_index:02d}_t{t:07.2f}.png"), img)


def _vision_stages(observe_fn, image, camera, profile, event) -> dict[str, Any]:
    stages: dict[str, np.ndarray] = {}

    def hook(name: str, img: np.ndarray) -> None:
        stages[name] = np.array(img, copy=True)

    observe_fn(image, camera, profile, debug=hook)
    return {"event": dict(event), "original": image.copy(), "stages": stages}


def _metrics(world, initial_standing, crop_area0, lat_rec, nav, eof_errors, false_eof, violations,
             max_outside_m, sim_t, wall_s, frames, last_obs) -> dict[str, Any]:
    c2 = world.cell_m ** 2
    standing = world.standing
    cut = world.cut_count
    crop0 = initial_standing
    missed = float((standing & crop0).sum()) * c2
    double = float(((cut >= 2) & crop0).sum()) * c2
    err = np.asarray(lat_rec["err_m"], dtype=float)
    runs_done = nav.run_index + (1 if nav.state.value == "done" else 0)
    n_turns = sum(1 for tr in nav.log.transitions if tr["event"] == "turn_done")
    return {
        "harvested_fraction": round(1.0 - missed / crop_area0, 5) if crop_area0 > 0 else None,
        "missed_area_m2": round(missed, 3),
        "double_cut_fraction": round(double / crop_area0, 5) if crop_area0 > 0 else None,
        "lateral_error_rms_cm": round(float(np.sqrt(np.mean(err ** 2))) * 100, 2) if len(err) else None,
        "lateral_error_max_cm": round(float(np.max(np.abs(err))) * 100, 2) if len(err) else None,
        "lateral_error_mean_cm": round(float(np.mean(err)) * 100, 2) if len(err) else None,
        "end_of_field_errors_m": [round(float(e), 3) for e in eof_errors],
        "end_of_field_sources": [e["source"] for e in nav.log.eof_events],
        "false_end_of_field": int(false_eof),
        "rejected_end_of_field_cues": len(nav.log.rejected_eof),
        "boundary_violations": int(violations),
        "max_outside_m": round(max_outside_m, 3),
        "laps": int(nav.runs[min(nav.run_index, len(nav.runs) - 1)].lap),
        "runs": int(runs_done),
        "planned_runs": len(nav.runs),
        "turns": int(n_turns),
        "final_state": nav.state.value,
        "stop_reason": nav.stop_reason or None,
        "sim_time_s": round(sim_t, 2),
        "wall_time_s": round(wall_s, 2),
        "frames": int(frames),
        "crop_area_m2": round(crop_area0, 3),
    }
