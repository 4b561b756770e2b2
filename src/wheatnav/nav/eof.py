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

from wheatnav.camera.model import CameraModel
from wheatnav.nav.config import EofConfig


def bar_front_signal(obs, camera: CameraModel, lat_from_m: float, lat_to_m: float,
                     ahead_m: float = 1.5, min_share: float = 0.3) -> tuple[float | None, float | None]:
    """The paper's cue measured straight ahead of the cutter bar from the crop mask's columns.

    Parameters
    ----------
    obs : CropObservation-like
        Needs ``bottom_rows`` and ``top_rows`` (int arrays per column, -1 where no crop); without
        them ``crop_distance_m`` and ``apparent_height_px`` are returned as they are.
    camera : CameraModel
        The camera the frame was taken with (its size must match the mask).
    lat_from_m, lat_to_m : float
        Lateral band (vehicle frame, + left, metres) whose columns are used, e.g. the part of the
        cutter bar well inside the crop; columns are where the ground ``ahead_m`` in front of the
        camera projects.
    min_share : float
        Fewer columns than this share holding crop means no crop ahead (None).

    Returns
    -------
    (crop_front_distance_m, apparent_height_px) : floats or None
        Ground distance camera -> foot of the nearest crop in the band (the image bottom's
        distance when the crop reaches it); median crop height in the band, pixels.
    """
    bottom = getattr(obs, "bottom_rows", None)
    top = getattr(obs, "top_rows", None)
    if bottom is None or top is None:
        return getattr(obs, "crop_distance_m", None), getattr(obs, "apparent_height_px", None)
    bottom = np.asarray(bottom)
    top = np.asarray(top)
    cam = camera if camera.width == bottom.size else camera.scaled(bottom.size, camera.height)
    lats = np.linspace(lat_from_m, lat_to_m, 9)
    _, cols = cam.ground_to_pixel(np.full(lats.shape, cam.forward_m + ahead_m), lats)
    cols = cols[np.isfinite(cols)]
    if cols.size == 0:
        return getattr(obs, "crop_distance_m", None), getattr(obs, "apparent_height_px", None)
    c0 = int(np.clip(np.floor(cols.min()), 0, bottom.size - 1))
    c1 = int(np.clip(np.ceil(cols.max()), 0, bottom.size - 1))
    b = bottom[c0 : c1 + 1].astype(float)
    t = top[c0 : c1 + 1].astype(float)
    have = b >= 0
    if have.mean() < min_share:
        return None, None
    r = float(np.median(b[have]))
    c = float((c0 + c1) / 2.0)
    gx, gy = cam.pixel_to_ground(np.array([r]), np.array([c]))
    d = float(np.hypot(gx[0] - cam.forward_m, gy[0] - cam.left_m))
    h = float(np.median(b[have] - t[have] + 1.0))
    return (d if np.isfinite(d) else None), h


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

    def __init__(self, config: EofConfig | None = None, expected_distance_m: float | None = None) -> None:
        self.config = config or EofConfig()
        self.expected_distance_m = expected_distance_m
        self.reset()

    def reset(self) -> None:
        n = self.config.baseline_frames
        self._d: deque[float] = deque(maxlen=n)
        self._h: deque[float] = deque(maxlen=n)
        self._count = 0
        self._reason = ""
        self.fired: EofEvent | None = None
        if self.expected_distance_m is not None:
            # The camera geometry says where the crop in front of the bar is: seed the baseline.
            self._d.extend([float(self.expected_distance_m)] * 3)

    def rearm(self) -> None:
        """After a rejected event: fire again later, keeping the learnt baseline."""
        self._count = 0
        self._reason = ""
        self.fired = None

    def defer(self) -> None:
        """Withhold the event just fired without losing its confirmation: the next frame that
        still shows the cue fires again at once (another signal must agree first)."""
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
            # Only frames like the baseline update it, so that a slow creep (a thinning block of
            # crop ahead) cannot lift the baseline until the real jump no longer stands out.
            if len(self._d) >= 3 and abs(d - float(np.median(self._d))) > 0.5 * self.config.jump_m:
                return
            self._d.append(float(d))
        if h is not None:
            self._h.append(float(h))
