"""``wheatnav segment``: standing-crop masks, figures and per-frame observations for images and videos."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import cv2

from wheatnav.atomic import write_bytes_atomic
from wheatnav.camera import CameraModel
from wheatnav.vision import io as vio
from wheatnav.vision.figure import three_panel
from wheatnav.vision.observe import observe
from wheatnav.vision.profile import load_profile

HELP = """INPUT may be image files, folders (searched recursively for images and videos; the
_mask/_classes/_fig/_labels companions are skipped) or video files (frames are named
<stem>_<frame>). A frame from `wheatnav render` uses the camera in its <stem>.json
unless --camera-* flags override it; other images use the default CameraModel at
their own size. Grayscale, 16-bit and RGBA files are converted (gray copied to three
channels, 16-bit scaled to 8-bit, alpha dropped). A bad file gives one line on stderr;
the batch goes on and the exit status is 1 at the end."""


def register(sub) -> None:
    p = sub.add_parser("segment", help="segment standing wheat in images/videos (masks, figures, JSON)",
                       description=HELP)
    p.add_argument("inputs", nargs="+", metavar="INPUT", help="images, folders or videos")
    p.add_argument("--profile", default=None, help="vision profile TOML (default: embedded default)")
    p.add_argument("--camera-height", type=float, default=None, metavar="M", help="camera height, metres")
    p.add_argument("--camera-pitch", type=float, default=None, metavar="DEG", help="camera pitch down, degrees")
    p.add_argument("--camera-hfov", type=float, default=None, metavar="DEG", help="horizontal field of view, degrees")
    p.add_argument("--masks-dir", default=None, metavar="D", help="write <stem>_mask.png here (255 = standing ripe wheat)")
    p.add_argument("--figures-dir", default=None, metavar="D", help="write three-panel <stem>_fig.png here")
    p.add_argument("--json", action="store_true", help="one JSON object per frame per line on stdout")
    p.set_defaults(func=run)


def _png(img) -> bytes:
    ok, buf = cv2.imencode(".png", img)
    if not ok:
        raise OSError("PNG encoding failed")
    return buf.tobytes()


def _camera_for(path: Path, shape, args) -> CameraModel:
    cam = vio.sidecar_camera(path) if path is not None else None
    rows, cols = shape[:2]
    if cam is None:
        cam = CameraModel(width=cols, height=rows)
    elif (cam.width, cam.height) != (cols, rows):
        cam = cam.scaled(cols, rows)
    try:
        return vio.camera_with_overrides(cam, args.camera_height, args.camera_pitch, args.camera_hfov)
    except ValueError as exc:
        raise ValueError(f"camera flags: {exc}") from None


def _process(image, name: str, stem: str, cam: CameraModel, prof, args) -> dict:
    if args.figures_dir:
        fig, obs = three_panel(image, cam, prof)
        write_bytes_atomic(Path(args.figures_dir) / f"{stem}_fig.png", _png(fig))
    else:
        obs = observe(image, cam, prof)
    if args.masks_dir:
        write_bytes_atomic(Path(args.masks_dir) / f"{stem}_mask.png", _png(obs.mask))
    rec = {"image": name}
    rec.update(obs.to_json())
    return rec


def run(args) -> int:
    prof = load_profile(args.profile)  # a bad profile is a one-line error for the whole run
    for flag, val, lo, hi in (("--camera-height", args.camera_height, 0.05, 10.0),
                              ("--camera-pitch", args.camera_pitch, -30.0, 89.0),
                              ("--camera-hfov", args.camera_hfov, 1.0, 170.0)):
        if val is not None and not (lo <= val <= hi):
            raise ValueError(f"{flag}={val}: must be in [{lo}, {hi}]")
    bad = 0
    frames = 0
    for path, kind in vio.expand_inputs(args.inputs):
        try:
            if kind == "missing":
                raise vio.InputError(f"{path}: no such file or folder")
            if kind == "empty":
                raise vio.InputError(f"{path}: folder holds no image or video")
            if kind == "image":
                img = vio.read_image(path)
                rec = _process(img, str(path), path.stem, _camera_for(path, img.shape, args), prof, args)
                frames += 1
                if args.json:
                    print(json.dumps(rec), flush=True)
            else:
                cam = None
                for i, img in enumerate(vio.video_frames(path)):
                    if cam is None or (cam.width, cam.height) != (img.shape[1], img.shape[0]):
                        cam = _camera_for(None, img.shape, args)
                    rec = _process(img, f"{path}#{i}", f"{path.stem}_{i:05d}", cam, prof, args)
                    rec["frame"] = i
                    frames += 1
                    if args.json:
                        print(json.dumps(rec), flush=True)
        except (ValueError, OSError) as exc:
            bad += 1
            msg = str(exc) if str(path) in str(exc) else f"{path}: {exc}"
            print(f"wheatnav segment: error: {msg}", file=sys.stderr, flush=True)
    if not args.json:
        print(f"segmented {frames} frame(s); {bad} bad input(s)", file=sys.stderr)
    return 1 if bad else 0
