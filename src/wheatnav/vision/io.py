"""Reading user images for the vision CLIs: documented conversions, one-line errors.

Conversions (so that any common image file gives an 8-bit BGR frame):

- grayscale (1 channel) -> BGR by copying the channel (it has no hue: no crop is found);
- 16-bit or 32-bit float -> 8-bit by scaling the full range (``value / 257`` for 16-bit,
  ``value * 255`` for floats in [0, 1]);
- BGRA / RGBA -> BGR by dropping the alpha channel (the colour is kept as stored);
- 2-channel (gray + alpha) -> gray -> BGR.
"""

from __future__ import annotations

import json
import os
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import replace
from pathlib import Path

import cv2
import numpy as np

from wheatnav.camera import CameraModel

IMAGE_EXTS = {".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff", ".webp", ".ppm", ".pgm", ".pnm"}
VIDEO_EXTS = {".mp4", ".avi", ".mov", ".mkv", ".webm", ".m4v", ".mpg", ".mpeg"}
# companion files that `wheatnav render` and `wheatnav segment` write beside frames
COMPANION_SUFFIXES = ("_mask", "_classes", "_fig", "_labels")


class InputError(ValueError):
    """A user input file cannot be used (one line naming the file)."""


def to_bgr8(image: np.ndarray, name: str = "image") -> np.ndarray:
    """Convert a decoded image to (rows, cols, 3) uint8 BGR (see the module conversions)."""
    if image is None:
        raise InputError(f"{name}: cannot decode (corrupt or not an image)")
    img = np.asarray(image)
    if img.size == 0 or img.ndim < 2 or img.shape[0] == 0 or img.shape[1] == 0:
        raise InputError(f"{name}: empty image")
    if img.shape[0] < 2 or img.shape[1] < 2:
        raise InputError(f"{name}: image of {img.shape[1]}x{img.shape[0]} px is too small (need >= 2x2)")
    if img.dtype == np.uint16:
        img = (img.astype(np.uint32) * 255 + 32767) // 65535
        img = img.astype(np.uint8)
    elif img.dtype in (np.float32, np.float64):
        img = np.clip(np.nan_to_num(img) * 255.0 + 0.5, 0, 255).astype(np.uint8)
    elif img.dtype != np.uint8:
        raise InputError(f"{name}: unsupported pixel type {img.dtype}")
    if img.ndim == 2:
        return cv2.cvtColor(img, cv2.COLOR_GRAY2BGR)
    ch = img.shape[2]
    if ch == 1:
        return cv2.cvtColor(img[:, :, 0], cv2.COLOR_GRAY2BGR)
    if ch == 2:
        return cv2.cvtColor(np.ascontiguousarray(img[:, :, 0]), cv2.COLOR_GRAY2BGR)
    if ch == 3:
        return np.ascontiguousarray(img)
    if ch == 4:
        return np.ascontiguousarray(img[:, :, :3])
    raise InputError(f"{name}: unsupported channel count {ch}")


@contextmanager
def quiet_opencv() -> Iterator[None]:
    """Silence OpenCV's own log lines (decoder warnings) while a user's file is read.

    A corrupt file must give one line naming it (`InputError`), not OpenCV's multi-line
    decoder chatter on stderr as well (FFmpeg's too: see below). The previous log level is restored on exit.
    """
    # FFmpeg logs through its own callback, read once when the first capture opens
    # (AV_LOG_QUIET = -8); a user's own setting wins.
    os.environ.setdefault("OPENCV_FFMPEG_LOGLEVEL", "-8")
    log = getattr(getattr(cv2, "utils", None), "logging", None)
    if log is None:
        yield
        return
    old = log.getLogLevel()
    log.setLogLevel(log.LOG_LEVEL_SILENT)
    try:
        yield
    finally:
        log.setLogLevel(old)


def read_image(path: str | Path) -> np.ndarray:
    """Read an image file as 8-bit BGR; `InputError` naming the file when it cannot be used."""
    p = Path(path)
    try:
        data = np.fromfile(p, dtype=np.uint8)
    except OSError as exc:
        raise InputError(f"{p}: cannot read ({exc.strerror or exc})") from None
    if data.size == 0:
        raise InputError(f"{p}: empty file")
    with quiet_opencv():
        img = cv2.imdecode(data, cv2.IMREAD_UNCHANGED)
    return to_bgr8(img, str(p))


def is_companion(path: Path) -> bool:
    """Whether a file is a mask/figure/class map written beside a frame (skipped in folders)."""
    return any(path.stem.endswith(s) for s in COMPANION_SUFFIXES)


def expand_inputs(inputs: list[str]) -> Iterator[tuple[Path, str]]:
    """Expand INPUT arguments into (path, kind) with kind ``image``, ``video``, ``missing`` or
    ``empty`` (a folder holding no image or video: a wrong folder is a bad input, not 0 frames).

    Folders give their image and video files (sorted, recursively), without companion files.
    """
    for raw in inputs:
        p = Path(raw)
        if p.is_dir():
            found = False
            for q in sorted(p.rglob("*")):
                if not q.is_file() or is_companion(q):
                    continue
                ext = q.suffix.lower()
                if ext in IMAGE_EXTS:
                    found = True
                    yield q, "image"
                elif ext in VIDEO_EXTS:
                    found = True
                    yield q, "video"
            if not found:
                yield p, "empty"
        elif p.is_file():
            yield p, ("video" if p.suffix.lower() in VIDEO_EXTS else "image")
        else:
            yield p, "missing"


def video_frames(path: Path) -> Iterator[np.ndarray]:
    """Frames of a video file as 8-bit BGR; `InputError` when it cannot be opened."""
    with quiet_opencv():
        cap = cv2.VideoCapture(str(path))
    try:
        if not cap.isOpened():
            raise InputError(f"{path}: cannot open video")
        n = 0
        while True:
            with quiet_opencv():
                ok, frame = cap.read()
            if not ok:
                break
            n += 1
            yield to_bgr8(frame, f"{path}[{n - 1}]")
        if n == 0:
            raise InputError(f"{path}: no frames could be decoded")
    finally:
        cap.release()


_CAMERA_KEYS = ("height_m", "pitch_deg", "yaw_deg", "hfov_deg", "width", "height", "forward_m", "left_m",
                "camera_matrix", "dist_coeffs")


def camera_from_dict(d: dict, name: str = "camera") -> CameraModel:
    """A CameraModel from ``CameraModel.to_dict()`` output (unknown keys ignored)."""
    if not isinstance(d, dict):
        raise InputError(f"{name}: camera must be an object")
    kw = {k: d[k] for k in _CAMERA_KEYS if k in d and d[k] is not None}
    for k in ("camera_matrix", "dist_coeffs"):
        if k in kw:
            kw[k] = tuple(float(v) for v in kw[k])
    for k in ("width", "height"):
        if k in kw:
            kw[k] = int(kw[k])
    try:
        return CameraModel(**kw)
    except (TypeError, ValueError) as exc:
        raise InputError(f"{name}: bad camera parameters ({exc})") from None


def sidecar_camera(image_path: Path) -> CameraModel | None:
    """Camera of a frame written by ``wheatnav render``: ``<stem>.json`` beside it, key ``camera``
    (also accepted under ``labels.camera``); None when there is none."""
    side = image_path.with_suffix(".json")
    if not side.is_file():
        return None
    try:
        data = json.loads(side.read_text("utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise InputError(f"{side}: unreadable sidecar JSON ({exc})") from None
    cam = data.get("camera") if isinstance(data, dict) else None
    if cam is None and isinstance(data, dict) and isinstance(data.get("labels"), dict):
        cam = data["labels"].get("camera")
    return None if cam is None else camera_from_dict(cam, str(side))


def camera_with_overrides(camera: CameraModel, height_m=None, pitch_deg=None, hfov_deg=None) -> CameraModel:
    """Replace mount height, pitch and field of view (a new hfov drops explicit intrinsics)."""
    kw = {}
    if height_m is not None:
        kw["height_m"] = float(height_m)
    if pitch_deg is not None:
        kw["pitch_deg"] = float(pitch_deg)
    if hfov_deg is not None:
        kw["hfov_deg"] = float(hfov_deg)
        kw["camera_matrix"] = None
    return replace(camera, **kw) if kw else camera
