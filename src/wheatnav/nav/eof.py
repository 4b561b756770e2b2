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

import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from wheatnav.camera.model import CameraModel
from wheatnav.nav.config import EofConfig


def solid_bottom_rows(mask: np.ndarray, camera: CameraModel, c0: int, c1: int, min_height_m: float,
                      min_fill: float = 0.5) -> np.ndarray:
    """Per column ``c0..c1`` of a crop mask: the lowest crop row that can be a stand's foot --
    at least ``min_fill`` of the rows a plant of ``min_height_m`` would span with its foot there
    (at that row's ground distance) are crop.

    A standing crop front is a block of crop in each column, from its foot up to its ears; the
    outline of the vehicle's shadow on a bare path, a weed tuft or a clod segmented as crop is a
    short run with soil above it. Taking the column's lowest crop pixel bridges such bits near
    the image bottom to the crop far beyond (the cue then stays at its in-crop baseline past the
    end: a wide headland shows the most path); this keeps only what a real stand could make. A
    fill, not an unbroken run: a stand's block has holes (sensor noise, the vehicle's shadow on
    it, unripe plants vision leaves out); demanding an unbroken run lifted the foot onto the
    crop above a fragmented stretch and made an in-crop distance jump there (12:00, camera
    noise 2, seed 2: a cue onset 0.4 m before the end, the next run 12.6 cm RMS).

    Parameters
    ----------
    mask : ndarray, (rows, cols) uint8 or bool
        Crop mask (nonzero = crop) at ``camera``'s size.
    camera : CameraModel
    c0, c1 : int
        Inclusive column range.
    min_height_m : float
        Lowest plant height that counts as a stand, metres (its window is
        ``camera.apparent_height_px(min_height_m, distance of the row)`` rows, at least one;
        clipped at the image top).
    min_fill : float
        Share of crop rows in that window, in (0, 1].

    Returns
    -------
    ndarray, (c1 - c0 + 1,) int32
        That row per column, -1 where the column has none.
    """
    if not 0.0 < min_fill <= 1.0:
        raise ValueError(f"min_fill = {min_fill!r}: must be in (0, 1]")
    sub = np.asarray(mask)[:, c0 : c1 + 1] > 0
    rows = sub.shape[0]
    need = np.maximum(1, np.round(_min_run_px(camera, rows, float(min_height_m), 0.5 * (c0 + c1)))).astype(int)
    rr = np.arange(rows)
    top = np.maximum(0, rr - need + 1)  # the window of each row: rows top..r
    cum = np.vstack([np.zeros((1, sub.shape[1]), np.int32), np.cumsum(sub, axis=0, dtype=np.int32)])
    crop = cum[rr + 1] - cum[top]
    ok = sub & (crop >= min_fill * (rr - top + 1)[:, None] - 1e-9)
    return np.where(ok.any(axis=0), rows - 1 - np.argmax(ok[::-1], axis=0), -1).astype(np.int32)


def _min_run_px(camera: CameraModel, rows: int, min_height_m: float, col: float) -> np.ndarray:
    """Apparent height (px) of a ``min_height_m`` plant whose foot is at each row (0 at and above
    the horizon, where every run counts)."""
    r = np.arange(rows, dtype=float)
    gx, gy = camera.pixel_to_ground(r, np.full(rows, col))
    d = np.hypot(gx - camera.forward_m, gy - camera.left_m)
    fin = np.isfinite(d) & (d > 0)
    need = np.zeros(rows)
    if fin.any():
        need[fin] = np.asarray(camera.apparent_height_px(min_height_m, d[fin]), dtype=float)
    return np.nan_to_num(need, nan=0.0, posinf=0.0)


def _band_front(obs, camera: CameraModel, lat_from_m: float, lat_to_m: float, ahead_m: float,
                min_share: float, min_height_m: float = 0.0):
    """The band's crop front as (row, column, height px, camera at the mask's size); "none" when the
    band holds no crop, None when the observation has no per-column extents. With
    ``min_height_m`` > 0 and the observation's mask, a column's front is its lowest crop run as
    tall as such a plant (`solid_bottom_rows`), not its lowest crop pixel."""
    bottom = getattr(obs, "bottom_rows", None)
    top = getattr(obs, "top_rows", None)
    if bottom is None or top is None:
        return None
    bottom = np.asarray(bottom)
    top = np.asarray(top)
    cam = camera if camera.width == bottom.size else camera.scaled(bottom.size, camera.height)
    lats = np.linspace(lat_from_m, lat_to_m, 9)
    _, cols = cam.ground_to_pixel(np.full(lats.shape, cam.forward_m + ahead_m), lats)
    cols = cols[np.isfinite(cols)]
    if cols.size == 0:
        return None
    c0 = int(np.clip(np.floor(cols.min()), 0, bottom.size - 1))
    c1 = int(np.clip(np.ceil(cols.max()), 0, bottom.size - 1))
    extent = bottom[c0 : c1 + 1].astype(float)
    b = extent
    t = top[c0 : c1 + 1].astype(float)
    mask = getattr(obs, "mask", None)
    if min_height_m > 0 and mask is not None and np.shape(mask)[1:] == (bottom.size,):
        b = solid_bottom_rows(mask, cam, c0, c1, min_height_m).astype(float)
    have = (b >= 0) & (t >= 0)
    if have.mean() < min_share:
        return "none"
    # The height stays the column's crop extent (lowest crop pixel to top): the stand rule moves
    # only the foot. In the crop, the vehicle's own shadow on the stand ahead (segmented as no
    # crop, with slivers left) lifts the stand's foot by a few rows; taken for the height too, it
    # shortened the in-crop height, and on a field with nothing beyond -- where the crop's far
    # end comes down the image as the bar nears the end line -- the height drop confirmed 0.3 m
    # before the end (bare neighbours, seed 1: 99.61 -> 97.44 %).
    return float(np.median(b[have])), float((c0 + c1) / 2.0), float(np.median(extent[have] - t[have] + 1.0)), cam


def bar_front_signal(obs, camera: CameraModel, lat_from_m: float, lat_to_m: float,
                     ahead_m: float = 1.5, min_share: float = 0.3,
                     min_height_m: float = 0.0) -> tuple[float | None, float | None]:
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
    min_height_m : float
        > 0: a column's crop front is its lowest crop run as tall as a plant of this height
        (`solid_bottom_rows`, needs ``obs.mask``); 0: its lowest crop pixel.

    Returns
    -------
    (crop_front_distance_m, apparent_height_px) : floats or None
        Ground distance camera -> foot of the nearest crop in the band (the image bottom's
        distance when the crop reaches it); median crop height in the band, pixels.
    """
    f = _band_front(obs, camera, lat_from_m, lat_to_m, ahead_m, min_share, min_height_m)
    if f is None:
        return getattr(obs, "crop_distance_m", None), getattr(obs, "apparent_height_px", None)
    if f == "none":
        return None, None
    r, c, h, cam = f
    gx, gy = cam.pixel_to_ground(np.array([r]), np.array([c]))
    d = float(np.hypot(gx[0] - cam.forward_m, gy[0] - cam.left_m))
    return (d if np.isfinite(d) else None), h


def bar_front_forward_m(obs, camera: CameraModel, lat_from_m: float, lat_to_m: float,
                        ahead_m: float = 1.5, min_share: float = 0.3, min_height_m: float = 0.0) -> float | None:
    """Where the crop front of `bar_front_signal` lies along the vehicle, metres ahead of the
    vehicle's reference point (the camera's frame: ``camera.forward_m`` is the camera); None
    without per-column extents, without crop in the band or above the horizon."""
    f = _band_front(obs, camera, lat_from_m, lat_to_m, ahead_m, min_share, min_height_m)
    if f is None or f == "none":
        return None
    r, c, _, cam = f
    gx, _ = cam.pixel_to_ground(np.array([r]), np.array([c]))
    return float(gx[0]) if np.isfinite(gx[0]) else None


class CueTrack:
    """One cue's run of consecutive frames along a run, read as a measurement of the end line.

    The cue appears on the first frame taken after the bar's corridor has left the last crop
    (the crop front at the bar is gone): the end line lies between the last frame without the
    cue and the first with it (`onset_line_m`). A distance jump also shows where the crop
    beyond is; given how far beyond the end line the plan puts it (gap, strips already cut),
    that places the end line again (`far_line_m`): the same place for the field's real end, a
    place still ahead when the corridor lost its crop early (a bare patch, crop vision missed),
    a place that moves from frame to frame when the "crop beyond" is not a fixed thing.

    All positions are distances driven in the run (odometry metres).
    """

    def __init__(self) -> None:
        self.reset()

    def reset(self) -> None:
        self.frames = 0
        self.reason = ""
        self.clear_m: float | None = None  # last frame without the cue
        self.onset_m: float | None = None  # first frame of the current run of cue frames
        self.far: list[tuple[float, float]] = []  # (where taken, far-front end line) this run of frames

    def note(self, reason: str, travelled_m: float, far_line_m: float | None = None) -> None:
        """Feed one frame: its cue reason ("" for none), where it was taken and, for a distance
        jump, the end line the crop beyond puts (None: not known)."""
        if not reason:
            self.frames = 0
            self.reason = ""
            self.onset_m = None
            self.far = []
            self.clear_m = float(travelled_m)
            return
        if self.frames == 0:
            self.onset_m = float(travelled_m)
            self.reason = reason
        self.frames += 1
        if far_line_m is not None and np.isfinite(far_line_m):
            self.far = [*self.far[-3:], (float(travelled_m), float(far_line_m))]

    def onset_line_m(self) -> float | None:
        """Where the cue says the end line is from its onset: halfway between the last frame
        without it and the first with it (the first alone after a long blind stretch)."""
        if self.onset_m is None:
            return None
        if self.clear_m is None or not (0.0 <= self.onset_m - self.clear_m <= 0.5):
            return self.onset_m
        return 0.5 * (self.clear_m + self.onset_m)

    def far_line_m(self, agree_m: float) -> float | None:
        """The end line by the crop beyond, once the last three frames' estimates agree within
        ``agree_m`` and stay put while the vehicle moves (they drift by less than half the
        distance driven between the first and the last: the vehicle's own shadow, or anything
        else that moves with it, drifts by all of it); their median, else None."""
        if len(self.far) < 3:
            return None
        (t0, f0), _, (t1, f1) = self.far[-3:]
        lines = [f for _, f in self.far[-3:]]
        if max(lines) - min(lines) > agree_m or abs(f1 - f0) > 0.5 * abs(t1 - t0):
            return None
        return float(np.median(lines))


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
    line_m : float or None
        Where the cue puts the end line, as distance driven in the run (`CueTrack`), metres:
        the bar is ``travelled_m - line_m`` past it (the confirmation's latency).
    """

    travelled_m: float
    reason: str
    baseline_distance_m: float | None
    line_m: float | None = None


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
        self.track = CueTrack()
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
               travelled_m: float, far_line_m: float | None = None) -> EofEvent | None:
        """Feed one observation; returns the event on the frame it fires (once per run).

        Parameters
        ----------
        crop_distance_m : float or None
            Ground distance camera -> nearest standing crop straight ahead (None: none seen).
        apparent_height_px : float or None
            Apparent height of that crop in the image, pixels.
        travelled_m : float
            Distance driven since the run started (odometry), metres.
        far_line_m : float, optional
            Where the crop front seen on this frame puts the end line if it is the crop beyond
            the field's end (distance driven, metres; see `CueTrack`); used on distance jumps.
        """
        reason = self.cue(crop_distance_m, apparent_height_px)
        # the track follows every frame, fired or not (the line it measures may still be ahead)
        self.track.note(reason, travelled_m, far_line_m if reason == "distance_jump" else None)
        if self.fired is not None:
            return None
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
                self.fired = EofEvent(travelled_m, self._reason, base, self.line_m())
                return self.fired
        else:
            self._count = 0
            self._reason = ""
            self._push(crop_distance_m, apparent_height_px)
        return None

    def line_m(self) -> float | None:
        """Where the current run of cue frames puts the end line (distance driven, metres):
        the crop beyond's line when it holds over three frames and lies more than
        ``far_tol_m`` ahead of the onset's (the corridor lost its crop before the end), else
        the onset's; None without a cue."""
        tr = self.track
        on = tr.onset_line_m()
        if on is None:
            return None
        far = tr.far_line_m(self.config.far_agree_m)
        return far if far is not None and far > on + self.config.far_tol_m else on

    def predicted_line_m(self, max_line_m: float = math.inf, past_run_m: float = math.inf) -> float | None:
        """The end line once the cue has said enough to act on it (the bar is to end the run when
        it gets there), else None.

        A distance jump whose crop beyond stands where the field plan puts the neighbouring crop
        for an end line at the onset (within ``far_tol_m``) is the end on its first frame:
        waiting for more frames would only put the bar farther past the line. Crop beyond
        farther than that: the end line is still ahead (`line_m`), once three frames agree on
        it; nearer than that (a hole in the stand), never (the confirmed cue is judged as
        before). A cue with no crop beyond (no crop ahead -- no neighbouring field --, a height
        drop, a front above the horizon, crop beyond so far that it would put the end line
        past ``max_line_m``, where it cannot be) needs ``predict_frames`` frames in a row; so
        does crop beyond nearer than the neighbouring crop that yet stands past the run's own
        end (its far line at or beyond ``past_run_m``): crop left in the strips already cut,
        not this run's (a hole in the stand has its crop before the run's end)."""
        tr = self.track
        on = tr.onset_line_m()
        if on is None or tr.frames == 0:
            return None
        c = self.config
        far = tr.far_line_m(c.far_agree_m)
        if far is not None and on + c.far_tol_m < far <= max_line_m:
            return far
        if tr.far and tr.far[-1][1] <= max_line_m:
            last = tr.far[-1][1]
            if abs(last - on) <= c.far_tol_m:
                return on
            # Farther: wait for three frames to agree on the line ahead. Nearer than the
            # plan's neighbouring crop (a hole in the stand, crop beyond it): no end by the plan,
            # left to the confirmed cue and its windows -- unless that crop lies past the run's
            # end (left in the cut strips beyond it: late laps, where the neighbour is 5-6 m
            # beyond the end line, ended by odometry 0.7 m late).
            if not (last < on - c.far_tol_m and last >= past_run_m):
                return None
        return on if tr.frames >= c.predict_frames else None

    def _push(self, d: float | None, h: float | None) -> None:
        if d is not None:
            # Only frames like the baseline update it, so that a slow creep (a thinning block of
            # crop ahead) cannot lift the baseline until the real jump no longer stands out.
            if len(self._d) >= 3 and abs(d - float(np.median(self._d))) > 0.5 * self.config.jump_m:
                return
            self._d.append(float(d))
        if h is not None:
            self._h.append(float(h))
