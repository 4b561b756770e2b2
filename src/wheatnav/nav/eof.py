"""End-of-field detection from consecutive camera observations (the paper's cue).

Inside a dense field the standing crop just ahead of the cutter bar is always at the same
distance from the camera and so has the same apparent height in the image. When the last of
this field's crop has been cut, the nearest standing crop is the neighbouring field beyond the
gap: farther away, so it appears shorter and nearer the horizon (pinhole) -- or there is no
crop ahead at all when there is no neighbouring field. The detector watches for that sudden
change against a running baseline and asks for it on several consecutive frames, so that one
noisy frame neither fires it nor spoils the baseline.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np

from wheatnav.nav.config import EofConfig


@dataclass(frozen=True)
class EofEvent:
    """The detector fired.

    Attributes
    ----------
    travelled_m : float
        Distance driven in this run when it fired, metres.
    reason : str
        "distance_jump", "height_drop" or "no_crop_ahead".
    baseline_distance_m : float or None
        Baseline crop-front distance before the change, metres.
    """

    travelled_m: float
    reason: str
    baseline_distance_m: float | None


class EndOfFieldDetector:
    """Stateful detector; call `update` once per observation, `reset` at the start of each run.

    Parameters
    ----------
    config : EofConfig
    """

    def __init__(self, config: EofConfig | None = None) -> None:
        self.config = config or EofConfig()
        self.reset()

    def reset(self) -> None:
        n = self.config.baseline_frames
        self._d: deque[float] = deque(maxlen=n)
        self._h: deque[float] = deque(maxlen=n)
        self._count = 0
        self._reason = ""
        self.fired: EofEvent | None = None

    def rearm(self) -> None:
        """After a rejected event: fire again later, keeping the learnt baseline."""
        self._count = 0
        self._reason = ""
        self.fired = None

    def cue(self, crop_distance_m: float | None, apparent_height_px: float | None) -> str:
        """Single-frame cue against the current baseline: a reason string, or "" for none."""
        c = self.config
        if crop_distance_m is None:
            return "no_crop_ahead"
        if len(self._d) >= 3:
            base_d = float(np.median(self._d))
            if crop_distance_m > base_d + c.jump_m:
                return "distance_jump"
        if apparent_height_px is not None and len(self._h) >= 3:
            base_h = float(np.median(self._h))
            if base_h > 0 and apparent_height_px < (1.0 - c.height_drop) * base_h:
                return "height_drop"
        return ""

    def update(self, crop_distance_m: float | None, apparent_height_px: float | None,
               travelled_m: float) -> EofEvent | None:
        """Feed one observation; returns the event on the frame it fires (once per run).

        Parameters
        ----------
        crop_distance_m : float or None
            Ground distance camera -> nearest standing crop straight ahead (None: none seen).
        apparent_height_px : float or None
            Apparent height of that crop in the image, pixels.
        travelled_m : float
            Distance driven since the run started (odometry), metres.
        """
        if self.fired is not None:
            return None
        reason = self.cue(crop_distance_m, apparent_height_px)
        if travelled_m < self.config.min_run_m:
            # Settling after a turn: learn the baseline, never fire.
            if not reason and crop_distance_m is not None:
                self._push(crop_distance_m, apparent_height_px)
            self._count = 0
            return None
        if reason:
            self._count += 1
            self._reason = self._reason or reason
            if self._count >= self.config.confirm_frames:
                base = float(np.median(self._d)) if self._d else None
                self.fired = EofEvent(travelled_m, self._reason, base)
                return self.fired
        else:
            self._count = 0
            self._reason = ""
            self._push(crop_distance_m, apparent_height_px)
        return None

    def _push(self, d: float | None, h: float | None) -> None:
        if d is not None:
            self._d.append(float(d))
        if h is not None:
            self._h.append(float(h))
