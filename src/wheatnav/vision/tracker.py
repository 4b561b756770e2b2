"""Closed-loop use: `VisionTracker` smooths single-frame observations over frames.

`observe()` stays pure and single-frame; the tracker keeps the little state a moving robot
benefits from: exponential smoothing of the steering error and the edge line, and a debounced
end-of-field cue (on after ``end_frames`` consecutive frames with the cue, off after as many
without), so one bad frame neither swerves nor turns the robot.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from wheatnav.camera import CameraModel
from wheatnav.vision.observe import CropObservation, DebugHook, observe
from wheatnav.vision.profile import Profile, load_profile


@dataclass(frozen=True)
class TrackerParams:
    """Smoothing of the tracker.

    Attributes
    ----------
    alpha : float
        Weight of the newest frame in the exponential smoothing, (0, 1].
    end_frames : int
        Consecutive frames needed to switch the end-of-field cue on (and off), >= 1.
    """

    alpha: float = 0.5
    end_frames: int = 3

    def __post_init__(self) -> None:
        if not (0.0 < self.alpha <= 1.0):
            raise ValueError(f"alpha={self.alpha!r}: must be in (0, 1]")
        if int(self.end_frames) != self.end_frames or self.end_frames < 1:
            raise ValueError(f"end_frames={self.end_frames!r}: must be an integer >= 1")


@dataclass
class VisionTracker:
    """Observe frames in sequence; returns observations with smoothed fields.

    ``update(image, camera)`` runs `observe` and returns a `CropObservation` whose
    ``steering_error``, ``centroid_x``, ``edge_offset_m`` and ``edge_angle_deg`` are smoothed
    over frames and whose ``end_of_field`` is debounced. Frames without crop reset nothing but
    the smoothing of what they lack.
    """

    profile: Profile = field(default_factory=lambda: load_profile(None))
    params: TrackerParams = field(default_factory=TrackerParams)
    _steer: float | None = None
    _centroid: float | None = None
    _edge: tuple[float, float] | None = None
    _end: bool = False
    _streak: int = 0
    frames: int = 0

    def reset(self) -> None:
        """Forget the history (e.g. after a turn onto a new pass)."""
        self._steer = self._centroid = self._edge = None
        self._end, self._streak, self.frames = False, 0, 0

    def _ema(self, old, new):
        if new is None:
            return old
        return new if old is None else old + self.params.alpha * (new - old)

    def update(self, image_bgr: np.ndarray, camera: CameraModel, debug: DebugHook | None = None) -> CropObservation:
        """Observe one frame and fold it into the history."""
        return self.fold(observe(image_bgr, camera, self.profile, debug))

    def fold(self, obs: CropObservation) -> CropObservation:
        """Fold an already computed single-frame observation into the history."""
        self.frames += 1
        if obs.crop_seen:
            self._steer = self._ema(self._steer, obs.steering_error)
            self._centroid = self._ema(self._centroid, obs.centroid_x)
        if obs.edge_offset_m is not None and obs.edge_angle_deg is not None:
            new = (obs.edge_offset_m, obs.edge_angle_deg)
            self._edge = new if self._edge is None else tuple(
                o + self.params.alpha * (n - o) for o, n in zip(self._edge, new, strict=True))
        # debounce: the cue flips after end_frames consecutive frames that disagree with it
        if obs.end_of_field != self._end:
            self._streak += 1
            if self._streak >= self.params.end_frames:
                self._end, self._streak = obs.end_of_field, 0
        else:
            self._streak = 0
        return replace(
            obs,
            steering_error=float(self._steer) if (obs.crop_seen and self._steer is not None) else 0.0,
            centroid_x=self._centroid if obs.crop_seen else None,
            edge_offset_m=None if self._edge is None or obs.edge_offset_m is None else float(self._edge[0]),
            edge_angle_deg=None if self._edge is None or obs.edge_angle_deg is None else float(self._edge[1]),
            end_of_field=self._end,
        )
