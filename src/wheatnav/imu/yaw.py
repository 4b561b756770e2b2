"""Turn rate about the vertical from a phone gyroscope mounted at any orientation.

The phone's gyroscope measures the angular rate in its own device frame. The vehicle's turn
rate is the component of that rate along the upward vertical, and the upward vertical in the
device frame is where the accelerometer points at rest (Android's accelerometer reads +g along
the axis that points up). So::

    yaw_rate = omega . g_hat        (CCW seen from above positive)

with ``g_hat`` the low-passed accelerometer direction. The same formula serves a phone lying
flat (``g_hat`` = +z), upright in a holder (+y), upside down (-z) or tilted. Linear
accelerations (braking, the centripetal pull of a turn) tilt the estimate a little; the error
goes as ``1 - cos(tilt)`` (a 5 deg error changes the rate by 0.4 %), and between accelerometer
samples the estimate is carried with the gyro (a fixed world direction seen from the device
turns by ``-omega x g``), so a change of tilt does not lag.
"""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass, field

from wheatnav.imu.gnsslogger import Record, SensorSample
from wheatnav.interfaces import YawRate

G_MPS2 = 9.80665


def vertical_rate_dps(gyro_radps: tuple[float, float, float],
                      up: tuple[float, float, float]) -> float:
    """Angular rate about ``up``, degrees per second, counter-clockwise seen from its tip.

    Parameters
    ----------
    gyro_radps : (3,) floats
        Device-frame angular rate, rad/s (Android: right-handed, CCW positive).
    up : (3,) floats
        Upward direction in the device frame (any length > 0), e.g. the accelerometer at rest.

    Raises
    ------
    ValueError
        ``up`` is zero or not finite.
    """
    n = math.sqrt(up[0] * up[0] + up[1] * up[1] + up[2] * up[2])
    if not (n > 0.0 and math.isfinite(n)):
        raise ValueError(f"up direction {tuple(up)!r} has no length")
    dot = gyro_radps[0] * up[0] + gyro_radps[1] * up[1] + gyro_radps[2] * up[2]
    return math.degrees(dot / n)


@dataclass(frozen=True)
class YawParams:
    """Parameters of `YawRateEstimator`.

    Attributes
    ----------
    gravity_tau_s : float
        Time constant of the accelerometer low-pass, seconds: long against the vehicle's
        jolts (~0.1 s), short against a change of mount.
    gravity_min_mps2, gravity_max_mps2 : float
        Accelerometer magnitudes outside this band (a knock, free fall) do not update gravity.
    max_gap_s : float
        A gap in the accelerometer stream longer than this restarts the low-pass from the
        next sample (the old direction may be stale), seconds.
    carry_with_gyro : bool
        Rotate the gravity estimate with the gyro between accelerometer samples.
    """

    gravity_tau_s: float = 1.0
    gravity_min_mps2: float = 0.5 * G_MPS2
    gravity_max_mps2: float = 1.5 * G_MPS2
    max_gap_s: float = 2.0
    carry_with_gyro: bool = True

    def __post_init__(self) -> None:
        if not self.gravity_tau_s > 0:
            raise ValueError(f"gravity_tau_s {self.gravity_tau_s!r} must be > 0")
        if not 0 <= self.gravity_min_mps2 < self.gravity_max_mps2:
            raise ValueError(f"gravity band {self.gravity_min_mps2!r}..{self.gravity_max_mps2!r} "
                             "must be 0 <= min < max")
        if not self.max_gap_s > 0:
            raise ValueError(f"max_gap_s {self.max_gap_s!r} must be > 0")


class GravityEstimator:
    """Low-passed accelerometer direction in the device frame, carried with the gyro.

    ``up`` is None until the first plausible accelerometer sample.
    """

    def __init__(self, params: YawParams | None = None):
        self.params = params or YawParams()
        self.g: list[float] | None = None
        self._t_accel: float | None = None
        self._t_gyro: float | None = None
        self.rejected = 0  # accelerometer samples outside the magnitude band

    @property
    def up(self) -> tuple[float, float, float] | None:
        return None if self.g is None else (self.g[0], self.g[1], self.g[2])

    def accel(self, t_s: float, a: tuple[float, float, float]) -> None:
        """Blend in one accelerometer reading (m/s^2, device frame) taken at ``t_s``."""
        p = self.params
        mag = math.sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2])
        if not p.gravity_min_mps2 <= mag <= p.gravity_max_mps2:
            self.rejected += 1
            return
        if self.g is None or self._t_accel is None or t_s - self._t_accel > p.max_gap_s:
            self.g = [a[0], a[1], a[2]]
            self._t_accel = t_s
            return
        dt = t_s - self._t_accel
        if dt <= 0:
            # Same timestamp or out of order (interleaved streams): no time for the filter.
            return
        k = 1.0 - math.exp(-dt / p.gravity_tau_s)
        g = self.g
        for i in range(3):
            g[i] += k * (a[i] - g[i])
        self._t_accel = t_s

    def gyro(self, t_s: float, w: tuple[float, float, float]) -> None:
        """Carry the estimate through one gyro interval (rad/s, device frame)."""
        t_prev, self._t_gyro = self._t_gyro, t_s
        if not self.params.carry_with_gyro or self.g is None or t_prev is None:
            return
        dt = t_s - t_prev
        if not 0 < dt <= self.params.max_gap_s:
            return
        g = self.g
        n0 = math.sqrt(g[0] * g[0] + g[1] * g[1] + g[2] * g[2])
        # d g / dt = -w x g for a direction fixed in the world, seen from the rotating device.
        cx = w[1] * g[2] - w[2] * g[1]
        cy = w[2] * g[0] - w[0] * g[2]
        cz = w[0] * g[1] - w[1] * g[0]
        g[0] -= cx * dt
        g[1] -= cy * dt
        g[2] -= cz * dt
        n1 = math.sqrt(g[0] * g[0] + g[1] * g[1] + g[2] * g[2])
        if n1 > 0:
            s = n0 / n1  # first-order step: keep the length
            g[0] *= s
            g[1] *= s
            g[2] *= s


@dataclass
class EstimatorStats:
    """Counts of what a `YawRateEstimator` used and dropped."""

    gyro_used: int = 0
    gyro_before_gravity: int = 0  # gyro samples before the first accelerometer sample
    duplicates: Counter = field(default_factory=Counter)  # Uncal* ignored beside calibrated
    not_newer: int = 0  # gyro samples not after the last used one (same sample twice, reordered)


class YawRateEstimator:
    """GnssLogger records in, `YawRate` samples (on the phone's clock) out.

    Gyro: the calibrated ``Gyro`` record where the log has it; ``UncalGyro`` minus its drift
    only while no ``Gyro`` record has been seen (logs carry both with the same timestamps, and
    using both would count every sample twice). The same rule picks ``Accel`` over
    ``UncalAccel``. A gyro sample not later than the last one used is dropped (the calibrated
    twin of an ``UncalGyro`` already used, a reordered line).
    """

    def __init__(self, params: YawParams | None = None):
        self.params = params or YawParams()
        self.gravity = GravityEstimator(self.params)
        self.stats = EstimatorStats()
        self._seen_cal = {"Gyro": False, "Accel": False}
        self._last_gyro_t: float | None = None

    def update(self, record: Record) -> YawRate | None:
        """Feed one record; returns a yaw-rate sample for a used gyro record, else None.

        ``t_s`` of the sample is the record's ``elapsedRealtimeNanos`` in seconds.
        """
        if not isinstance(record, SensorSample):
            return None
        kind = record.kind
        base = kind[5:] if kind.startswith("Uncal") else kind
        if base not in self._seen_cal:
            return None
        if kind == base:
            self._seen_cal[base] = True
        elif self._seen_cal[base]:
            self.stats.duplicates[kind] += 1
            return None
        t = record.t_s
        v = record.calibrated()
        if base == "Accel":
            self.gravity.accel(t, v)
            return None
        if self._last_gyro_t is not None and t <= self._last_gyro_t:
            self.stats.not_newer += 1
            return None
        self._last_gyro_t = t
        self.gravity.gyro(t, v)
        up = self.gravity.up
        if up is None:
            self.stats.gyro_before_gravity += 1
            return None
        self.stats.gyro_used += 1
        return YawRate(t, vertical_rate_dps(v, up))


def yaw_rates(records, params: YawParams | None = None) -> tuple[list[YawRate], YawRateEstimator]:
    """The yaw-rate samples of a sequence of records, and the estimator (for its stats)."""
    est = YawRateEstimator(params)
    out = [s for s in (est.update(r) for r in records) if s is not None]
    return out, est


def tilt_deg(up: tuple[float, float, float]) -> dict[str, float]:
    """Angles of the device axes from the upward vertical, degrees (0: the axis points up,
    90: horizontal, 180: down). A phone flat on its back has ``z`` 0; upright in portrait ``y`` 0."""
    n = math.sqrt(sum(c * c for c in up))
    if not n > 0:
        raise ValueError(f"up direction {tuple(up)!r} has no length")
    return {ax: math.degrees(math.acos(max(-1.0, min(1.0, c / n)))) for ax, c in zip("xyz", up, strict=True)}
