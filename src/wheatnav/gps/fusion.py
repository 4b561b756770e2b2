"""GPS + odometry position estimate: a small extended Kalman filter in numpy.

State ``[x_m, y_m, heading_rad, speed_scale]`` in the local ENU frame of the field
(x east, y north, heading counter-clockwise from east, as `Pose2D`). Odometry (measured
speed and front-wheel steering angle) drives a kinematic bicycle model between fixes
and through GPS outages; ``speed_scale`` learns the odometry's scale error (wheel
slip, tyre radius). GPS fixes (already in ENU metres, see
`wheatnav.field.geodetic_to_enu`) correct the position; a fix whose innovation fails a
chi-square gate is rejected as an outlier (multipath, a jump) -- unless several in a
row disagree, in which case the filter was wrong and re-initialises on the GPS.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class FusionParams:
    """Filter parameters (natural units).

    Attributes
    ----------
    wheelbase_m : float
        Distance front to rear axle, metres.
    speed_sigma_frac : float
        1-sigma odometry speed error as a fraction of speed.
    steering_sigma_deg : float
        1-sigma steering angle error, degrees.
    position_noise_m_per_sqrt_s : float
        Unmodelled motion (bumps, side slip), metres per sqrt(second).
    heading_noise_rad_per_sqrt_s : float
        Unmodelled yaw, rad per sqrt(second).
    scale_noise_per_sqrt_s : float
        Random walk of the speed scale factor per sqrt(second).
    gate_chi2 : float
        Reject a fix whose squared Mahalanobis innovation exceeds this (2 dof; 13.8 = 99.9 %).
    max_consecutive_rejects : int
        After this many rejected fixes in a row, reset the position on the GPS.
    heading_init_distance_m : float
        Before the heading is known, move this far between fixes to initialise it.
    """

    wheelbase_m: float = 1.0
    speed_sigma_frac: float = 0.05
    steering_sigma_deg: float = 2.0
    position_noise_m_per_sqrt_s: float = 0.05
    heading_noise_rad_per_sqrt_s: float = 0.01
    scale_noise_per_sqrt_s: float = 0.002
    gate_chi2: float = 13.8
    max_consecutive_rejects: int = 5
    heading_init_distance_m: float = 3.0

    def __post_init__(self):
        if not self.wheelbase_m > 0:
            raise ValueError(f"wheelbase_m {self.wheelbase_m!r} must be > 0")
        if not self.gate_chi2 > 0:
            raise ValueError(f"gate_chi2 {self.gate_chi2!r} must be > 0")


@dataclass(frozen=True)
class Estimate:
    """Filter output.

    Attributes
    ----------
    t_s : float
        Time of the estimate, seconds.
    x_m, y_m : float
        ENU position, metres.
    heading_rad : float or None
        Heading CCW from east, radians in (-pi, pi]; None until known.
    speed_scale : float
        Learnt odometry scale factor.
    sigma_xy_m : float
        1-sigma horizontal position uncertainty (sqrt of the mean of the xy variances), metres.
    since_fix_s : float
        Seconds since the last accepted GPS fix.
    covariance : ndarray, shape (4, 4)
    """

    t_s: float
    x_m: float
    y_m: float
    heading_rad: float | None
    speed_scale: float
    sigma_xy_m: float
    since_fix_s: float
    covariance: np.ndarray


class PositionFilter:
    """EKF fusing odometry (predict) and GPS ENU fixes (update). See the module docstring."""

    def __init__(self, params: FusionParams | None = None):
        self.p = params or FusionParams()
        self.x = np.zeros(4)
        self.P = np.eye(4)
        self.t_s: float | None = None
        self.initialised = False
        self.heading_known = False
        self.last_fix_s: float | None = None
        self._first_fix: tuple[float, float] | None = None
        self._odo = (0.0, 0.0)  # speed m/s, steering rad held until the next sample
        self.rejected = 0
        self.accepted = 0
        self._rejects_in_row = 0

    # ------------------------------------------------------------------ predict

    def set_odometry(self, speed_mps: float, steering_deg: float) -> None:
        """Latest odometry sample; it drives the motion model until the next one."""
        if not (math.isfinite(speed_mps) and math.isfinite(steering_deg)):
            raise ValueError(f"odometry speed {speed_mps!r} / steering {steering_deg!r} not finite")
        self._odo = (float(speed_mps), math.radians(steering_deg))

    def predict(self, t_s: float) -> None:
        """Propagate the state to time ``t_s`` (seconds) with the held odometry."""
        if self.t_s is None:
            self.t_s = float(t_s)
            return
        dt = float(t_s) - self.t_s
        if dt < 0:
            raise ValueError(f"time {t_s!r} goes back before {self.t_s!r}")
        # Sub-steps keep the linearisation good through long outages and tight turns.
        # (capped: a long pause must not cost unbounded time).
        steps = min(200, max(1, math.ceil(dt / 0.1)))
        h = dt / steps
        for _ in range(steps):
            self._predict_step(h)
        self.t_s = float(t_s)

    def _predict_step(self, dt: float) -> None:
        p = self.p
        v_odo, delta = self._odo
        x, y, th, s = self.x
        v = s * v_odo
        tan_d = math.tan(delta)
        c, si = math.cos(th), math.sin(th)
        self.x = np.array([x + v * c * dt, y + v * si * dt, _wrap(th + v * tan_d / p.wheelbase_m * dt), s])
        F = np.eye(4)
        F[0, 2] = -v * si * dt
        F[1, 2] = v * c * dt
        F[0, 3] = v_odo * c * dt
        F[1, 3] = v_odo * si * dt
        F[2, 3] = v_odo * tan_d / p.wheelbase_m * dt
        # Odometry input noise mapped through the model: speed and steering.
        sv = p.speed_sigma_frac * abs(v_odo) + 0.01
        sd = math.radians(p.steering_sigma_deg)
        G = np.zeros((4, 2))
        G[0, 0] = s * c * dt
        G[1, 0] = s * si * dt
        G[2, 0] = s * tan_d / p.wheelbase_m * dt
        G[2, 1] = v / p.wheelbase_m / math.cos(delta) ** 2 * dt
        Q = G @ np.diag([sv**2, sd**2]) @ G.T
        Q += np.diag([p.position_noise_m_per_sqrt_s**2 * dt, p.position_noise_m_per_sqrt_s**2 * dt,
                      p.heading_noise_rad_per_sqrt_s**2 * dt, p.scale_noise_per_sqrt_s**2 * dt])
        self.P = F @ self.P @ F.T + Q

    # ------------------------------------------------------------------ update

    def update_gps(self, t_s: float, x_m: float, y_m: float, sigma_m: float,
                   track_rad: float | None = None) -> bool:
        """Fuse one GPS position (ENU metres, 1-sigma ``sigma_m``) at time ``t_s``.

        ``track_rad`` (course over ground, CCW from east) helps initialise the heading.
        Returns True when accepted, False when gated out as an outlier.
        """
        if not (math.isfinite(x_m) and math.isfinite(y_m) and sigma_m > 0):
            raise ValueError(f"GPS position {x_m!r}, {y_m!r} / sigma {sigma_m!r} not usable")
        self.predict(t_s)
        z = np.array([x_m, y_m])
        if not self.initialised:
            self.x = np.array([x_m, y_m, 0.0, 1.0])
            self.P = np.diag([sigma_m**2, sigma_m**2, math.pi**2, 0.05**2])
            self.initialised = True
            self._first_fix = (x_m, y_m)
            self._accept(t_s)
            self._maybe_init_heading(z, track_rad)
            return True
        R = np.eye(2) * sigma_m**2
        H = np.zeros((2, 4))
        H[0, 0] = H[1, 1] = 1.0
        innov = z - self.x[:2]
        S = H @ self.P @ H.T + R
        d2 = float(innov @ np.linalg.solve(S, innov))
        if self.heading_known and d2 > self.p.gate_chi2:
            self.rejected += 1
            self._rejects_in_row += 1
            if self._rejects_in_row >= self.p.max_consecutive_rejects:
                # The GPS keeps disagreeing: trust it, restart position and heading.
                self.initialised = False
                self.heading_known = False
                self._rejects_in_row = 0
                return self.update_gps(t_s, x_m, y_m, sigma_m, track_rad)
            return False
        K = self.P @ H.T @ np.linalg.inv(S)
        self.x = self.x + K @ innov
        self.x[2] = _wrap(self.x[2])
        self.P = (np.eye(4) - K @ H) @ self.P
        self.P = 0.5 * (self.P + self.P.T)
        self._accept(t_s)
        self._maybe_init_heading(z, track_rad)
        return True

    def update_fix(self, t_s: float, fix, origin) -> bool:
        """Fuse a `Fix` (WGS84) about a field `Origin`; a `NoFix` only advances the
        prediction (returns False). Uses the fix's own error estimate and course."""
        if not getattr(fix, "has_fix", False):
            self.predict(t_s)
            return False
        from wheatnav.field.enu import geodetic_to_enu

        e, n, _ = geodetic_to_enu(fix.lat_deg, fix.lon_deg, None, origin)
        track = None
        if fix.track_deg is not None and (fix.speed_mps or 0.0) > 0.5:
            track = track_deg_to_heading_rad(fix.track_deg)
        return self.update_gps(t_s, e, n, fix.horizontal_sigma_m(), track_rad=track)

    def _accept(self, t_s: float) -> None:
        self.accepted += 1
        self._rejects_in_row = 0
        self.last_fix_s = float(t_s)

    def _maybe_init_heading(self, z: np.ndarray, track_rad: float | None) -> None:
        if self.heading_known:
            return
        heading = None
        if track_rad is not None and abs(self._odo[0]) > 0.5:
            heading = track_rad
        elif self._first_fix is not None:
            d = z - np.array(self._first_fix)
            if float(np.hypot(*d)) >= self.p.heading_init_distance_m:
                heading = math.atan2(d[1], d[0])
                if self._odo[0] < 0:
                    heading = _wrap(heading + math.pi)
        if heading is not None:
            self.x[2] = heading
            self.P[2, :] = self.P[:, 2] = 0.0
            self.P[2, 2] = math.radians(15.0) ** 2
            self.heading_known = True

    # ------------------------------------------------------------------ output

    def estimate(self) -> Estimate | None:
        """The current estimate, or None before the first fix."""
        if not self.initialised:
            return None
        since = 0.0 if self.last_fix_s is None or self.t_s is None else self.t_s - self.last_fix_s
        return Estimate(
            t_s=float(self.t_s or 0.0),
            x_m=float(self.x[0]),
            y_m=float(self.x[1]),
            heading_rad=float(self.x[2]) if self.heading_known else None,
            speed_scale=float(self.x[3]),
            sigma_xy_m=float(math.sqrt(max(0.0, 0.5 * (self.P[0, 0] + self.P[1, 1])))),
            since_fix_s=float(since),
            covariance=self.P.copy(),
        )


def _wrap(a: float) -> float:
    return (a + math.pi) % (2 * math.pi) - math.pi


def track_deg_to_heading_rad(track_deg: float) -> float:
    """Course over ground (degrees clockwise from north) to heading CCW from east, radians."""
    return _wrap(math.radians(90.0 - track_deg))
