"""Kinematic bicycle model of the paper's platform: front steering motor, two rear drive wheels.

Reference point is the centre of the rear axle (``Pose2D`` of the vehicle). Heading is
counter-clockwise from +x (east). The cutter bar is a straight segment across the front,
``cutter_forward_m`` ahead of the rear axle.

The model adds the effects that make real vehicles miss their line: a steering motor with a
rate limit, a drive with an acceleration limit, a pure actuator delay, longitudinal wheel slip
(the vehicle covers less ground than its wheels report) and side slip (a lateral drift
proportional to speed). Slip is a seeded, slowly varying random process, so runs are
deterministic.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, replace

import numpy as np
from shapely.geometry import MultiPoint, Polygon

from wheatnav.camera.model import Pose2D
from wheatnav.interfaces import DriveCommand, Odometry


@dataclass(frozen=True)
class VehicleParams:
    """Geometry and limits of the platform (natural units).

    Attributes
    ----------
    wheelbase_m : float
        Rear axle to front (steered) axle, metres.
    length_m, width_m : float
        Body footprint, metres (without the cutter bar).
    rear_overhang_m : float
        Body extent behind the rear axle, metres.
    max_steer_deg : float
        Front-wheel steering limit, degrees (both sides).
    max_steer_rate_dps : float
        Steering motor slew rate, degrees per second.
    max_speed_mps : float
        Drive speed limit (both directions), m/s.
    max_accel_mps2 : float
        Drive acceleration limit, m/s^2.
    delay_s : float
        Pure delay between a command and its effect on the motors, seconds.
    slip : float
        Wheel slip / side slip magnitude, fraction [0, 0.1]: the ground speed is up to ``slip``
        below the wheel speed and the lateral drift speed is up to ``slip`` times the speed.
    slip_tau_s : float
        Correlation time of the slip process, seconds.
    cutter_width_m : float
        Cutter bar width, metres.
    cutter_forward_m : float
        Cutter bar ahead of the rear axle, metres.
    cutter_left_m : float
        Lateral offset of the bar's centre, metres (+ left).
    """

    wheelbase_m: float = 0.9
    length_m: float = 1.6
    width_m: float = 1.0
    rear_overhang_m: float = 0.3
    max_steer_deg: float = 40.0
    max_steer_rate_dps: float = 90.0
    max_speed_mps: float = 1.0
    max_accel_mps2: float = 1.0
    delay_s: float = 0.1
    slip: float = 0.0
    slip_tau_s: float = 4.0
    cutter_width_m: float = 1.2
    cutter_forward_m: float = 1.4
    cutter_left_m: float = -0.5

    def __post_init__(self) -> None:
        checks = {
            "wheelbase_m": (0.1, 10.0), "length_m": (0.1, 20.0), "width_m": (0.1, 10.0),
            "rear_overhang_m": (0.0, 5.0), "max_steer_deg": (1.0, 80.0),
            "max_steer_rate_dps": (1.0, 1000.0), "max_speed_mps": (0.01, 10.0),
            "max_accel_mps2": (0.01, 20.0), "delay_s": (0.0, 2.0), "slip": (0.0, 0.1),
            "slip_tau_s": (0.1, 100.0), "cutter_width_m": (0.1, 10.0),
            "cutter_forward_m": (0.0, 10.0), "cutter_left_m": (-5.0, 5.0),
        }
        for name, (lo, hi) in checks.items():
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and lo <= v <= hi):
                raise ValueError(f"vehicle.{name}={v!r}: must be a number in [{lo}, {hi}]")

    @property
    def min_turn_radius_m(self) -> float:
        """Rear-axle turning radius at full steering lock, metres."""
        return self.wheelbase_m / math.tan(math.radians(self.max_steer_deg))

    @classmethod
    def from_section(cls, section: object) -> VehicleParams:
        """Build from a scenario ``[vehicle]`` section (attribute or mapping access); unknown keys ignored."""
        names = cls.__dataclass_fields__.keys()
        if isinstance(section, dict):
            items = section
        else:
            items = {n: getattr(section, n) for n in names if hasattr(section, n)}
        return cls(**{k: float(v) for k, v in items.items() if k in names})


@dataclass(frozen=True)
class VehicleState:
    """True state of the simulated vehicle.

    Attributes
    ----------
    pose : Pose2D
        Rear-axle centre and heading (world).
    steer_deg : float
        Actual front-wheel angle, degrees (+ left).
    speed_mps : float
        Wheel (drive) speed, m/s.
    t_s : float
        Simulation time, seconds.
    odometer_m : float
        Distance the wheels report (signed sum), metres.
    """

    pose: Pose2D
    steer_deg: float = 0.0
    speed_mps: float = 0.0
    t_s: float = 0.0
    odometer_m: float = 0.0


def arc_step(pose: Pose2D, distance_m: float, curvature_1pm: float) -> Pose2D:
    """Exact motion along a circular arc (or a line when the curvature is ~0).

    Parameters
    ----------
    pose : Pose2D
        Start pose of the rear axle.
    distance_m : float
        Signed arc length (negative = reverse), metres.
    curvature_1pm : float
        Signed path curvature (1/m, + turning left when moving forward).

    Returns
    -------
    Pose2D
    """
    th = pose.heading_rad
    k = curvature_1pm
    s = distance_m
    if abs(k * s) < 1e-9:
        return Pose2D(pose.x_m + s * math.cos(th), pose.y_m + s * math.sin(th), th)
    th2 = th + k * s
    return Pose2D(
        pose.x_m + (math.sin(th2) - math.sin(th)) / k,
        pose.y_m - (math.cos(th2) - math.cos(th)) / k,
        th2,
    )


def local_to_world(pose: Pose2D, forward_m, left_m) -> tuple[np.ndarray, np.ndarray]:
    """Vehicle-frame points (forward, left) to world (x, y), metres."""
    c, s = math.cos(pose.heading_rad), math.sin(pose.heading_rad)
    f = np.asarray(forward_m, dtype=np.float64)
    lft = np.asarray(left_m, dtype=np.float64)
    return pose.x_m + c * f - s * lft, pose.y_m + s * f + c * lft


def world_to_local(pose: Pose2D, x_m, y_m) -> tuple[np.ndarray, np.ndarray]:
    """World points (x, y) to the vehicle frame (forward, left), metres."""
    c, s = math.cos(pose.heading_rad), math.sin(pose.heading_rad)
    dx = np.asarray(x_m, dtype=np.float64) - pose.x_m
    dy = np.asarray(y_m, dtype=np.float64) - pose.y_m
    return c * dx + s * dy, -s * dx + c * dy


def footprint(params: VehicleParams, pose: Pose2D) -> Polygon:
    """Body footprint polygon (world metres), cutter bar excluded."""
    r = -params.rear_overhang_m
    f = params.length_m - params.rear_overhang_m
    w = params.width_m / 2.0
    x, y = local_to_world(pose, [r, f, f, r], [w, w, -w, -w])
    return Polygon(np.stack([x, y], axis=1))


def cutter_segment(params: VehicleParams, pose: Pose2D) -> np.ndarray:
    """Cutter bar end points, shape (2, 2): rows (left end, right end), world (x, y) metres."""
    hw = params.cutter_width_m / 2.0
    x, y = local_to_world(
        pose, [params.cutter_forward_m] * 2, [params.cutter_left_m + hw, params.cutter_left_m - hw]
    )
    return np.stack([x, y], axis=1)


def swept_cutter(params: VehicleParams, a: Pose2D, b: Pose2D, depth_m: float = 0.02) -> Polygon:
    """Area swept by the cutter bar between two close poses (world polygon).

    The bar is given a small depth so that a standing pose still cuts the strip under it.
    Callers keep the rotation between poses small (< ~10 degrees).
    """
    pts = []
    for p in (a, b):
        seg = cutter_segment(params, p)
        c, s = math.cos(p.heading_rad), math.sin(p.heading_rad)
        off = np.array([c, s]) * depth_m / 2.0
        pts.extend([seg[0] + off, seg[1] + off, seg[0] - off, seg[1] - off])
    return MultiPoint([tuple(q) for q in pts]).convex_hull


class _SlipProcess:
    """Seeded slowly varying slip: longitudinal fraction in [0, s], lateral ratio in [-s, s]."""

    def __init__(self, slip: float, tau_s: float, seed: int) -> None:
        self.slip = slip
        self.tau = tau_s
        self.rng = np.random.default_rng(seed)
        # A persistent lateral bias (a field slope) plus a random walk around it.
        self.bias = float(self.rng.choice([-1.0, 1.0])) * 0.5
        self.u_long = float(self.rng.uniform(0, 1))
        self.u_lat = float(self.rng.uniform(-1, 1))

    def step(self, dt: float) -> tuple[float, float]:
        if self.slip <= 0.0:
            return 0.0, 0.0
        a = math.exp(-dt / self.tau)
        sd = math.sqrt(max(1.0 - a * a, 0.0))
        # Ornstein-Uhlenbeck processes: u_long around 0.5 in [0, 1], u_lat around 0 in [-1, 1].
        self.u_long = 0.5 + a * (self.u_long - 0.5) + sd * float(self.rng.normal(0.0, 0.3))
        self.u_long = min(max(self.u_long, 0.0), 1.0)
        self.u_lat = a * self.u_lat + sd * float(self.rng.normal(0.0, 0.6))
        self.u_lat = min(max(self.u_lat, -1.0), 1.0)
        lat = min(max(self.bias + 0.5 * self.u_lat, -1.0), 1.0)
        return self.slip * self.u_long, self.slip * lat


class Vehicle:
    """Simulated platform driven by `DriveCommand`s.

    Parameters
    ----------
    params : VehicleParams
    pose : Pose2D
        Initial rear-axle pose.
    seed : int
        Seed of the slip process.
    """

    def __init__(self, params: VehicleParams, pose: Pose2D, seed: int = 0) -> None:
        self.params = params
        self.state = VehicleState(pose=pose)
        self._slip = _SlipProcess(params.slip, params.slip_tau_s, seed)
        self._queue: deque[tuple[float, DriveCommand]] = deque()
        self._active = DriveCommand(0.0, 0.0, cutter_on=False)
        self.last_slip = (0.0, 0.0)

    @property
    def pose(self) -> Pose2D:
        return self.state.pose

    @property
    def cutter_on(self) -> bool:
        """Whether the cutter bar runs now (after the actuator delay)."""
        return bool(self._active.cutter_on and not self._active.stop)

    def command(self, cmd: DriveCommand) -> None:
        """Queue a command; it takes effect ``delay_s`` later."""
        self._queue.append((self.state.t_s + self.params.delay_s, cmd))

    def odometry(self) -> Odometry:
        """What the wheel encoders and the steering potentiometer report."""
        st = self.state
        return Odometry(t_s=st.t_s, speed_mps=st.speed_mps, steering_deg=st.steer_deg)

    def step(self, dt: float) -> VehicleState:
        """Advance by ``dt`` seconds (exact arc for the constant part of the step)."""
        if dt <= 0:
            raise ValueError(f"dt={dt!r}: must be > 0 s")
        p = self.params
        st = self.state
        t_end = st.t_s + dt
        while self._queue and self._queue[0][0] <= t_end + 1e-12:
            self._active = self._queue.popleft()[1]
        cmd = self._active
        target_v = 0.0 if cmd.stop else max(-p.max_speed_mps, min(p.max_speed_mps, cmd.speed_mps))
        target_d = max(-p.max_steer_deg, min(p.max_steer_deg, cmd.steering_deg))
        max_dd = p.max_steer_rate_dps * dt
        steer_new = st.steer_deg + max(-max_dd, min(max_dd, target_d - st.steer_deg))
        max_dv = p.max_accel_mps2 * dt
        v_new = st.speed_mps + max(-max_dv, min(max_dv, target_v - st.speed_mps))
        # Trapezoidal means over the step, then one exact arc.
        v_mean = 0.5 * (st.speed_mps + v_new)
        d_mean = 0.5 * (st.steer_deg + steer_new)
        s_long, s_lat = self._slip.step(dt)
        self.last_slip = (s_long, s_lat)
        ground = v_mean * dt * (1.0 - s_long)
        curv = math.tan(math.radians(d_mean)) / p.wheelbase_m
        pose = arc_step(st.pose, ground, curv)
        if s_lat:
            # Side slip: drift along the left normal at the mean heading.
            th = 0.5 * (st.pose.heading_rad + pose.heading_rad)
            lat = s_lat * abs(v_mean) * dt
            pose = Pose2D(pose.x_m - math.sin(th) * lat, pose.y_m + math.cos(th) * lat, pose.heading_rad)
        self.state = VehicleState(
            pose=pose, steer_deg=steer_new, speed_mps=v_new, t_s=t_end,
            odometer_m=st.odometer_m + v_mean * dt,
        )
        return self.state

    def reset_pose(self, pose: Pose2D) -> None:
        """Place the vehicle (tests, scenario start)."""
        self.state = replace(self.state, pose=pose)
