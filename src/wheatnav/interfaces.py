"""Sensor and actuator interfaces shared by the simulator and the real robot.

Data flows one way: camera frame -> vision observation -> navigator -> drive
command -> actuator. The simulator (``wheatnav.sim``) and the real robot
(phone camera, ``wheatnav.gps``, ``wheatnav.motor``) implement these same
protocols, so one navigator drives both.

Expected outcomes ("no frame yet", "no fix yet", "not connected") are values,
not exceptions.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np


@dataclass(frozen=True)
class Frame:
    """One camera frame.

    Attributes
    ----------
    image : ndarray, shape (rows, cols, 3), uint8
        BGR image (OpenCV order).
    t_s : float
        Capture time, seconds (monotonic clock of the source).
    """

    image: np.ndarray
    t_s: float


@dataclass(frozen=True)
class DriveCommand:
    """What the navigator asks of the platform.

    Attributes
    ----------
    steering_deg : float
        Front-wheel steering angle, degrees, positive = turn left (counter-clockwise).
    speed_mps : float
        Forward speed of the rear drive wheels, m/s (negative = reverse).
    cutter_on : bool
        Whether the cutter bar runs.
    stop : bool
        Stop all motors (overrides speed).
    """

    steering_deg: float = 0.0
    speed_mps: float = 0.0
    cutter_on: bool = True
    stop: bool = False


STOP = DriveCommand(0.0, 0.0, cutter_on=False, stop=True)


class ActuatorState(enum.Enum):
    """Link state reported by an actuator."""

    NOT_CONNECTED = "not_connected"
    READY = "ready"
    STOPPED = "stopped"  # motors stopped by a timeout or a stop command
    ESTOP = "estop"  # emergency stop latched until an explicit reset
    FAULT = "fault"


@dataclass(frozen=True)
class Odometry:
    """Measured motion of the platform.

    Attributes
    ----------
    t_s : float
        Time of the measurement, seconds.
    speed_mps : float
        Measured forward speed, m/s.
    steering_deg : float
        Measured front-wheel steering angle, degrees, positive left.
    """

    t_s: float
    speed_mps: float
    steering_deg: float


@dataclass(frozen=True)
class YawRate:
    """Turn rate of the platform about the vertical, from the phone's gyroscope.

    Wheel odometry over-reads under wheel slip, so a turn integrated from the wheels and the
    steering angle ends off in heading; a phone's calibrated MEMS gyroscope measures the turn
    itself (bias ~0.01-0.1 deg/s), whatever the wheels do.

    Attributes
    ----------
    t_s : float
        Time of the measurement, seconds (same clock as the odometry and frames).
    yaw_rate_dps : float
        Turn rate about the upward vertical, degrees per second, positive counter-clockwise
        (to the left) seen from above.
    """

    t_s: float
    yaw_rate_dps: float


@runtime_checkable
class YawRateSource(Protocol):
    """Anything that yields `YawRate` samples (simulated gyro, a phone's sensor stream)."""

    def read(self) -> YawRate | None:
        """The latest sample, or ``None`` when there is none (no gyroscope, no sample yet)."""
        ...


@runtime_checkable
class CameraSource(Protocol):
    """Anything that yields camera frames."""

    def read(self) -> Frame | None:
        """The next frame, or ``None`` when none is available yet."""
        ...


@runtime_checkable
class Actuator(Protocol):
    """Anything that moves the platform: simulated vehicle, Arduino link, MAVLink rover."""

    def send(self, command: DriveCommand) -> None:
        """Apply a drive command (non-blocking)."""
        ...

    def state(self) -> ActuatorState:
        """Current link state."""
        ...

    def odometry(self) -> Odometry | None:
        """Latest measured motion, or ``None`` when not known."""
        ...

    def close(self) -> None:
        """Stop the motors and release the link."""
        ...
