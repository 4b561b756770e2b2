"""Simulated phone gyroscope: the vehicle's true turn rate about the vertical, with a phone's errors.

Every phone of the kit (~USD 200 Android phones) has a calibrated 3-axis MEMS gyroscope
(Android ``TYPE_GYROSCOPE``: the OS removes the factory and drift-estimated bias). The phone
lies flat or upright on the mast; its axis closest to the vertical measures the yaw rate. What is
left of the errors, and the figures used by default:

* **Bias** (a constant offset per run): ``bias_dps`` = 0.05 deg/s, 1 sigma, drawn from the seed.
  Consumer IMUs in phones (Bosch BMI160/BMI260, ST LSM6DS3/LSM6DSO, TDK ICM-4x6xx) have a zero-rate
  offset of +-0.5..3 deg/s out of the factory; Android's calibrated stream (the one
  ``gnsslogger``'s ``Gyro`` lines carry) removes all but ~0.01-0.1 deg/s, which is what a
  still phone shows in our real logs (``/work/shared/data/nmea/phone-gnsslogger/``).
* **Bias random walk**: ``bias_walk_dps`` = 0.005 deg/s per minute, 1 sigma, growing with the
  square root of time (bias instability of these parts: 2-10 deg/h = 0.0006-0.003 deg/s, plus
  temperature drift in the sun; a harvest is 10 min).
* **White noise** per sample: ``noise_dps`` = 0.2 deg/s, 1 sigma, at the control rate (20 Hz):
  the parts' noise density is 0.004-0.015 deg/s/sqrt(Hz) (0.03-0.1 deg/s at 50 Hz bandwidth);
  engine and cutter vibration on a small reaper make it several times that.
* **Scale-factor error**: ``scale_error`` = 0.005 (0.5 %), 1 sigma, drawn from the seed
  (datasheets: +-0.5..2 % uncalibrated; Android does not calibrate the scale).

The gyroscope draws from its own random stream (``[seed, 0x6E0]``): switching it on or off does
not shift the vehicle's slip process or the renderer's noise. Same seed, same samples.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from wheatnav.interfaces import YawRate


@dataclass(frozen=True)
class GyroParams:
    """Error figures of the simulated gyroscope (natural units; see the module docstring).

    Attributes
    ----------
    enabled : bool
        False: no gyroscope (`SimGyro.read` always returns None).
    bias_dps : float
        1-sigma constant bias per run, deg/s.
    bias_walk_dps : float
        1-sigma random-walk change of the bias per minute, deg/s.
    noise_dps : float
        1-sigma white noise per sample, deg/s.
    scale_error : float
        1-sigma scale-factor error, fraction.
    """

    enabled: bool = True
    bias_dps: float = 0.05
    bias_walk_dps: float = 0.005
    noise_dps: float = 0.2
    scale_error: float = 0.005

    def __post_init__(self) -> None:
        checks = {"bias_dps": (0.0, 5.0), "bias_walk_dps": (0.0, 1.0), "noise_dps": (0.0, 10.0),
                  "scale_error": (0.0, 0.1)}
        for name, (lo, hi) in checks.items():
            v = getattr(self, name)
            if isinstance(v, bool) or not (isinstance(v, (int, float)) and lo <= v <= hi):
                raise ValueError(f"gyro.{name}={v!r}: must be a number in [{lo}, {hi}]")
        if not isinstance(self.enabled, bool):
            raise ValueError(f"gyro.enabled={self.enabled!r}: must be true or false")

    @classmethod
    def from_section(cls, section: Any) -> GyroParams:
        """From a scenario ``[gyro]`` section (attribute access); missing keys: the defaults."""
        d = cls()
        kw = {n: getattr(section, n, getattr(d, n)) for n in cls.__dataclass_fields__}
        return cls(**kw)


class SimGyro:
    """A `wheatnav.interfaces.YawRateSource` for the simulator.

    The harness calls `sense` after each vehicle step with the heading change over it; `read`
    then returns that step's sample once (None until the next step).

    Parameters
    ----------
    params : GyroParams
    seed : int
        The scenario's seed (the gyroscope's stream is ``[seed, 0x6E0]``).
    """

    def __init__(self, params: GyroParams, seed: int = 0) -> None:
        self.params = params
        self.rng = np.random.default_rng([int(seed), 0x6E0])
        self.bias_dps = float(self.rng.normal(0.0, params.bias_dps))
        self.scale = 1.0 + float(self.rng.normal(0.0, params.scale_error))
        self._latest: YawRate | None = None

    def sense(self, t_s: float, dheading_rad: float, dt_s: float) -> YawRate | None:
        """Measure one step: the true mean yaw rate over the last ``dt_s`` seconds (heading
        change ``dheading_rad``, CCW +), with scale error, bias and noise. Returns the sample
        (also what `read` gives next), None when the gyroscope is off."""
        if dt_s <= 0:
            raise ValueError(f"dt_s={dt_s!r}: must be > 0 s")
        p = self.params
        if not p.enabled:
            self._latest = None
            return None
        d = (dheading_rad + math.pi) % (2.0 * math.pi) - math.pi
        true_dps = math.degrees(d) / dt_s
        if p.bias_walk_dps > 0:
            self.bias_dps += float(self.rng.normal(0.0, p.bias_walk_dps * math.sqrt(dt_s / 60.0)))
        noise = float(self.rng.normal(0.0, p.noise_dps)) if p.noise_dps > 0 else 0.0
        self._latest = YawRate(t_s=float(t_s), yaw_rate_dps=true_dps * self.scale + self.bias_dps + noise)
        return self._latest

    def read(self) -> YawRate | None:
        """The latest sample, once; None when there is none (gyroscope off, no new step)."""
        s, self._latest = self._latest, None
        return s
