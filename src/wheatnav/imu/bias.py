"""Gyro bias from standstills (zero-rate update).

A parked vehicle does not turn, so whatever the gyro reads about the vertical while the
platform stands still is bias (plus noise, which averages out). The caller says when the
platform stands still (wheel speed 0, motors stopped); `ZeroRateBias` averages the yaw rate
over each standstill, after a settling time (the body still rocks when the wheels stop), and
subtracts the latest estimate from every sample afterwards.

Phone gyroscopes are factory- and run-time calibrated (``Gyro`` records; Android keeps
estimating the drift), so the bias left is typically 0.01-0.1 deg/s; over a 60 s run
0.1 deg/s is 6 deg of heading, worth removing at every stop.
"""

from __future__ import annotations

from dataclasses import dataclass

from wheatnav.interfaces import YawRate


@dataclass(frozen=True)
class BiasParams:
    """Parameters of `ZeroRateBias`.

    Attributes
    ----------
    settle_s : float
        Samples in the first ``settle_s`` seconds of a standstill are not used, seconds.
    min_duration_s : float
        A standstill must give this much averaged time before its mean becomes the estimate.
    max_bias_dps : float
        A standstill whose mean exceeds this in magnitude is not believed (the platform was
        moving after all, someone turned it by hand): the estimate is kept, degrees/s.
    """

    settle_s: float = 0.5
    min_duration_s: float = 1.0
    max_bias_dps: float = 1.0

    def __post_init__(self) -> None:
        for name in ("settle_s", "min_duration_s"):
            if not getattr(self, name) >= 0:
                raise ValueError(f"{name} {getattr(self, name)!r} must be >= 0")
        if not self.max_bias_dps > 0:
            raise ValueError(f"max_bias_dps {self.max_bias_dps!r} must be > 0")


class ZeroRateBias:
    """Running zero-rate bias estimate.

    Attributes
    ----------
    bias_dps : float
        The estimate subtracted from samples, degrees/s (``initial_dps`` until a standstill has
        given one).
    updates : int
        How many standstills set the estimate.
    rejected : int
        Standstills whose mean exceeded ``max_bias_dps``.
    """

    def __init__(self, params: BiasParams | None = None, initial_dps: float = 0.0):
        self.params = params or BiasParams()
        self.bias_dps = float(initial_dps)
        self.updates = 0
        self.rejected = 0
        self._still_since: float | None = None
        self._sum = 0.0  # integral of the rate over the standstill's used part, deg
        self._dur = 0.0
        self._last_t: float | None = None

    @property
    def standstill_mean_dps(self) -> float | None:
        """Mean rate of the current standstill so far (None when too short to say)."""
        return self._sum / self._dur if self._dur > 0 else None

    def update(self, sample: YawRate, stationary: bool) -> YawRate:
        """Take one raw sample and whether the platform stands still; returns it corrected.

        Each sample stands for the interval since the previous one (the sources' samples are
        means over that interval), so the standstill mean is time-weighted.
        """
        t = sample.t_s
        dt = 0.0 if self._last_t is None else t - self._last_t
        self._last_t = t
        if not stationary:
            self._close()
            return YawRate(t, sample.yaw_rate_dps - self.bias_dps)
        if self._still_since is None:
            self._still_since = t
            self._sum = self._dur = 0.0
        elif t - self._still_since > self.params.settle_s and dt > 0:
            # The interval must lie wholly inside the settled part.
            used = min(dt, t - self._still_since - self.params.settle_s)
            self._sum += sample.yaw_rate_dps * used
            self._dur += used
            self._adopt(final=False)
        return YawRate(t, sample.yaw_rate_dps - self.bias_dps)

    def _adopt(self, final: bool) -> None:
        if self._dur < self.params.min_duration_s or self._dur <= 0:
            return
        mean = self._sum / self._dur
        if abs(mean) > self.params.max_bias_dps:
            if final:
                self.rejected += 1
            return
        if final:
            self.updates += 1
        self.bias_dps = mean

    def _close(self) -> None:
        if self._still_since is not None:
            self._adopt(final=True)
        self._still_since = None
        self._sum = self._dur = 0.0
