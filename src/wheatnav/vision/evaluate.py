"""Quality of the standing-crop mask on labelled datasets (``wheatnav render`` output).

A dataset folder holds frames ``<stem>.png`` with ``<stem>_mask.png`` (255 = standing ripe
wheat), optionally ``<stem>_classes.png`` (class code per pixel) and ``<stem>.json`` (camera,
time, labels, ``class_codes``, ``end_of_field``, conditions). Three methods are scored:

- ``pipeline``: `wheatnav.vision.observe` with the given profile;
- ``no_lines``: the same without the vertical-line stage (colour mask closed into regions);
- ``inrange``: a fixed yellow ``cv2.inRange`` (OpenCV HSV 15-35, S and V 60-255), as is.
"""

from __future__ import annotations

import json
from collections import defaultdict
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np

from wheatnav.camera import CameraModel
from wheatnav.vision import io as vio
from wheatnav.vision.observe import _measure, _segment, observation_from_mask
from wheatnav.vision.profile import Profile, load_profile

METHODS = ("pipeline", "no_lines", "inrange")
REJECT_CLASSES = ("stubble", "straw", "weed", "unripe")
DEFAULT_CLASS_CODES = {"sky": 0, "soil": 1, "crop": 2, "stubble": 3, "straw": 4, "weed": 5, "unripe": 6,
                       "neighbour_crop": 8, "vehicle": 9}
INRANGE_LO = (15, 60, 60)
INRANGE_HI = (35, 255, 255)


def _gamma(img, g):
    lut = np.clip(255.0 * (np.arange(256) / 255.0) ** g + 0.5, 0, 255).astype(np.uint8)
    return cv2.LUT(img, lut)


def _gains(img, b, g, r):
    return np.clip(img.astype(np.float32) * np.array([b, g, r], np.float32), 0, 255).astype(np.uint8)


def _noise(img, sigma, seed):
    rng = np.random.default_rng(seed)
    return np.clip(img + rng.normal(0.0, sigma, img.shape), 0, 255).astype(np.uint8)


def _hue_shift(img, deg):
    # rotate every hue (S, V kept): a renderer or camera that draws the wheat yellower
    hsv = cv2.cvtColor(img, cv2.COLOR_BGR2HSV_FULL)
    hsv[..., 0] = ((hsv[..., 0].astype(np.int32) + int(round(deg * 256 / 360))) % 256).astype(np.uint8)
    return cv2.cvtColor(hsv, cv2.COLOR_HSV2BGR_FULL)


def _jpeg(img, q):
    ok, buf = cv2.imencode(".jpg", img, [cv2.IMWRITE_JPEG_QUALITY, q])
    return cv2.imdecode(buf, cv2.IMREAD_COLOR)


#: Image perturbations for robustness checks (``wheatnav evaluate --perturb NAME``): other
#: cameras and renderers differ in tone curve, white balance, noise, sharpness and compression.
PERTURBATIONS = {
    "gamma0.6": lambda im, s: _gamma(im, 0.6),
    "gamma1.6": lambda im, s: _gamma(im, 1.6),
    "dark0.6": lambda im, s: _gains(im, 0.6, 0.6, 0.6),
    "bright1.4": lambda im, s: _gains(im, 1.4, 1.4, 1.4),
    "warm": lambda im, s: _gains(im, 0.85, 1.0, 1.12),
    "cool": lambda im, s: _gains(im, 1.15, 1.0, 0.88),
    "yellow8": lambda im, s: _hue_shift(im, 8.0),
    "noise12": lambda im, s: _noise(im, 12.0, s),
    "blur": lambda im, s: cv2.GaussianBlur(im, (0, 0), 1.5),
    "jpeg30": lambda im, s: _jpeg(im, 30),
    "half-res": lambda im, s: cv2.resize(cv2.resize(im, None, fx=0.5, fy=0.5, interpolation=cv2.INTER_AREA),
                                         (im.shape[1], im.shape[0]), interpolation=cv2.INTER_LINEAR),
}


def inrange_baseline(image_bgr: np.ndarray) -> np.ndarray:
    """The fixed yellow ``cv2.inRange`` baseline mask (OpenCV hue 15-35 = 30-70 deg)."""
    hsv = cv2.cvtColor(image_bgr, cv2.COLOR_BGR2HSV)
    return cv2.inRange(hsv, INRANGE_LO, INRANGE_HI)


def iou(pred: np.ndarray, truth: np.ndarray) -> float:
    """Intersection over union of two masks (1.0 when both are empty)."""
    p, t = pred > 0, truth > 0
    u = int(np.count_nonzero(p | t))
    return 1.0 if u == 0 else int(np.count_nonzero(p & t)) / u


@dataclass
class FrameResult:
    name: str
    groups: list
    iou: dict
    rejected: dict  # method -> class -> (rejected px, total px)
    end_label: bool | None
    end_pred: dict
    centroid_err: dict = field(default_factory=dict)


def _class_name_map(meta: dict, folder: Path | None = None) -> dict:
    """Class name -> code: the frame's ``class_codes``, else the folder's ``dataset.json``
    ``classes`` list (code = index), else the project's codes."""
    codes = meta.get("class_codes")
    if isinstance(codes, dict) and codes:
        return {str(k): int(v) for k, v in codes.items()}
    if folder is not None:
        ds = _dataset_index(folder)
        names = ds.get("classes") if isinstance(ds, dict) else None
        if isinstance(names, list) and names:
            return {str(n): i for i, n in enumerate(names)}
    return dict(DEFAULT_CLASS_CODES)


def _dataset_index(folder: Path) -> dict:
    f = folder / "dataset.json"
    if not f.is_file():
        return {}
    try:
        return json.loads(f.read_text("utf-8"))
    except (OSError, ValueError):
        return {}


def _conditions(meta: dict, folder: Path | None = None) -> list[str]:
    # condition names: the frame's own keys (ours: "conditions"; the renderer: "presets",
    # "preset", "condition"), in the frame or under its "labels", else the folder's dataset.json
    ds = _dataset_index(folder) if folder is not None else {}
    for src in (meta, meta.get("labels") or {}, ds, ds.get("scenario") if isinstance(ds.get("scenario"), dict) else {}):
        if not isinstance(src, dict):
            continue
        for key in ("conditions", "presets", "condition", "preset"):
            c = src.get(key)
            if isinstance(c, str) and c:
                return [c]
            if isinstance(c, (list, tuple)) and c:
                return [str(x) for x in c]
    return []


def frame_groups(meta: dict, folder: Path | None = None) -> list[str]:
    """Evaluation groups of a frame: ``time HH:00``, its conditions (``conditions``,
    ``presets``, ``condition`` or ``preset`` in the sidecar JSON, its ``labels`` or the
    folder's ``dataset.json``) else the name of its dataset folder (``set NAME``), and the
    renderer's pose ``kind`` (``kind NAME``) when given."""
    groups = []
    t = meta.get("time") or (meta.get("labels") or {}).get("time")
    if isinstance(t, str) and ":" in t:
        try:
            groups.append(f"time {int(t.split(':')[0]):02d}:00")
        except ValueError:
            pass
    conds = _conditions(meta, folder)
    for c in conds:
        groups.append(f"cond {c}")
    kind = meta.get("kind")
    if isinstance(kind, str) and kind:
        groups.append(f"kind {kind}")   # the renderer's pose plan: along the edge, field end, ...
    if not conds and folder is not None:
        groups.append(f"set {folder.name}")
    return groups


def end_label(meta: dict, end_distance_m: float = 1.5):
    """The single-frame end-of-field label of a frame, or None.

    An explicit ``end_of_field`` bool (in the sidecar JSON or its ``labels``) wins. Otherwise,
    for a ``wheatnav render`` frame, it is derived from the renderer's straight-ahead labels:
    with standing crop of the field straight ahead (``crop_front_distance_m``), the frame is
    an end of field when that run ends (``crop_run_end_m``) less than ``end_distance_m``
    ahead. With no crop straight ahead the frame is unlabelled (None): the camera may look
    along the stubble beside the edge, where the labels cannot tell an end from a pass.
    """
    for src in (meta, meta.get("labels") or {}):
        if isinstance(src, dict) and isinstance(src.get("end_of_field"), bool):
            return src["end_of_field"]
    for src in (meta, meta.get("labels") or {}):
        if not isinstance(src, dict) or "crop_front_distance_m" not in src:
            continue
        front, run_end = src.get("crop_front_distance_m"), src.get("crop_run_end_m", "missing")
        if not isinstance(front, (int, float)) or run_end == "missing":
            return None
        return bool(isinstance(run_end, (int, float)) and run_end < end_distance_m)
    return None


def evaluate_frame(image_path: Path, profile: Profile, perturb: str | None = None) -> FrameResult:
    img = vio.read_image(image_path)
    if perturb is not None:
        img = PERTURBATIONS[perturb](img, abs(hash(image_path.name)) % (2**31))
    stem = image_path.with_suffix("")
    gt_path = Path(f"{stem}_mask.png")
    gt = cv2.imread(str(gt_path), cv2.IMREAD_GRAYSCALE)
    if gt is None:
        raise vio.InputError(f"{gt_path}: missing or unreadable ground-truth mask")
    if gt.shape != img.shape[:2]:
        raise vio.InputError(f"{gt_path}: size {gt.shape[::-1]} differs from the frame {img.shape[1::-1]}")
    meta = {}
    side = image_path.with_suffix(".json")
    if side.is_file():
        meta = json.loads(side.read_text("utf-8"))
    cam = vio.sidecar_camera(image_path) or CameraModel(width=img.shape[1], height=img.shape[0])
    if (cam.width, cam.height) != (img.shape[1], img.shape[0]):
        cam = cam.scaled(img.shape[1], img.shape[0])
    cls = cv2.imread(f"{stem}_classes.png", cv2.IMREAD_GRAYSCALE)
    codes = _class_name_map(meta, image_path.parent)
    masks, ends = {}, {}
    m, region, c2, thr = _segment(img, cam, profile, None, True)
    obs = _measure(m, region, c2, profile, thr)
    masks["pipeline"], ends["pipeline"] = m, obs.end_of_field
    m2, region2, _c, thr2 = _segment(img, cam, profile, None, False)
    masks["no_lines"], ends["no_lines"] = m2, _measure(m2, region2, c2, profile, thr2).end_of_field
    m3 = inrange_baseline(img)
    masks["inrange"], ends["inrange"] = m3, observation_from_mask(m3, cam, profile).end_of_field
    ious = {k: iou(v, gt) for k, v in masks.items()}
    rej: dict = {k: {} for k in masks}
    if cls is not None and cls.shape == gt.shape:
        for cname in REJECT_CLASSES:
            code = codes.get(cname)
            if code is None:
                continue
            sel = cls == code
            n = int(np.count_nonzero(sel))
            if n == 0:
                continue
            for k, v in masks.items():
                rej[k][cname] = (int(np.count_nonzero(sel & (v == 0))), n)
    cerr = {}
    gt_obs_cx = _centroid(gt)
    for k, v in masks.items():
        c = _centroid(v)
        if gt_obs_cx is not None and c is not None:
            cerr[k] = abs(c - gt_obs_cx)
    groups = frame_groups(meta, image_path.parent)
    if perturb is not None:
        groups = [f"perturb {perturb}"]
    return FrameResult(str(image_path), groups, ious, rej, end_label(meta), ends, cerr)


def _centroid(mask):
    mom = cv2.moments(mask, binaryImage=True)
    if mom["m00"] <= 0:
        return None
    half = (mask.shape[1] - 1) / 2.0
    return (mom["m10"] / mom["m00"] - half) / half


def dataset_frames(dirs: list[str]) -> list[Path]:
    out = []
    for d in dirs:
        p = Path(d)
        if not p.is_dir():
            raise vio.InputError(f"{p}: not a folder")
        for q in sorted(p.rglob("*")):
            if q.suffix.lower() in (".png", ".jpg", ".jpeg") and not vio.is_companion(q) and q.is_file():
                out.append(q)
    return out


def summarise(results: list[FrameResult]) -> dict:
    """Mean IoU per group and method, rejection per class, end-of-field accuracy."""
    groups = defaultdict(list)
    for r in results:
        perturbed = any(g.startswith("perturb ") for g in r.groups)
        if not perturbed:
            groups["overall"].append(r)
        for g in r.groups:
            groups[g].append(r)
    results = [r for r in results if not any(g.startswith("perturb ") for g in r.groups)]
    out = {"groups": {}, "rejection": {}, "end_of_field": {}, "centroid_abs_err": {}}
    for g, rs in sorted(groups.items(), key=lambda kv: (kv[0] != "overall", kv[0])):
        out["groups"][g] = {"n": len(rs), **{m: float(np.mean([r.iou[m] for r in rs])) for m in METHODS},
                            "pipeline_min": float(np.min([r.iou["pipeline"] for r in rs]))}
    for m in METHODS:
        per = {}
        tot_r = tot_n = 0
        for cname in REJECT_CLASSES:
            a = sum(r.rejected[m].get(cname, (0, 0))[0] for r in results)
            n = sum(r.rejected[m].get(cname, (0, 0))[1] for r in results)
            if n:
                per[cname] = a / n
            tot_r += a
            tot_n += n
        if tot_n:
            per["all"] = tot_r / tot_n
        out["rejection"][m] = per
        lab = [(r.end_label, r.end_pred[m]) for r in results if r.end_label is not None]
        if lab:
            acc = float(np.mean([a == b for a, b in lab]))
            pos = [b for a, b in lab if a]
            neg = [not b for a, b in lab if not a]
            out["end_of_field"][m] = {"accuracy": acc, "n": len(lab),
                                      "recall": float(np.mean(pos)) if pos else None,
                                      "specificity": float(np.mean(neg)) if neg else None}
        ce = [r.centroid_err[m] for r in results if m in r.centroid_err]
        if ce:
            out["centroid_abs_err"][m] = float(np.mean(ce))
    return out


def markdown_table(summary: dict) -> str:
    lines = ["| group | frames | IoU pipeline | (worst frame) | IoU no vertical-line stage | IoU fixed inRange |",
             "|---|---:|---:|---:|---:|---:|"]
    for g, v in summary["groups"].items():
        lines.append(f"| {g} | {v['n']} | {v['pipeline']:.3f} | {v['pipeline_min']:.3f} | {v['no_lines']:.3f} | "
                     f"{v['inrange']:.3f} |")
    lines.append("")
    lines.append("| rejected share of pixels | " + " | ".join(METHODS) + " |")
    lines.append("|---|" + "---:|" * len(METHODS))
    for cname in (*REJECT_CLASSES, "all"):
        vals = [summary["rejection"].get(m, {}).get(cname) for m in METHODS]
        if all(v is None for v in vals):
            continue
        lines.append(f"| {cname} | " + " | ".join("-" if v is None else f"{v:.3f}" for v in vals) + " |")
    if summary["end_of_field"]:
        lines.append("")
        lines.append("| single-frame end of field | " + " | ".join(METHODS) + " |")
        lines.append("|---|" + "---:|" * len(METHODS))
        for key in ("accuracy", "recall", "specificity"):
            vals = [summary["end_of_field"].get(m, {}).get(key) for m in METHODS]
            lines.append(f"| {key} | " + " | ".join("-" if v is None else f"{v:.3f}" for v in vals) + " |")
        n = next(iter(summary["end_of_field"].values()))["n"]
        lines.append(f"| labelled frames | {n} | {n} | {n} |")
    if summary["centroid_abs_err"]:
        vals = [summary["centroid_abs_err"].get(m) for m in METHODS]
        lines.append("")
        lines.append("| mean abs centroid error (image half-widths) | " + " | ".join(METHODS) + " |")
        lines.append("|---|" + "---:|" * len(METHODS))
        lines.append("| centroid_x | " + " | ".join("-" if v is None else f"{v:.4f}" for v in vals) + " |")
    return "\n".join(lines)


def evaluate_dirs(dirs: list[str], profile: Profile | None = None, on_error=None,
                  perturb: list[str] | None = None, every: int = 1) -> tuple[dict, list, int]:
    """Evaluate every frame of the folders (and, per named perturbation, every ``every``-th
    frame perturbed, in its own group). Returns (summary, per-frame results, bad frames)."""
    prof = profile or load_profile(None)
    for name in perturb or ():
        if name not in PERTURBATIONS:
            raise ValueError(f"--perturb {name!r}: unknown; known: {', '.join(PERTURBATIONS)}")
    results, bad = [], 0
    frames = dataset_frames(dirs)
    for p in frames:
        try:
            results.append(evaluate_frame(p, prof))
        except (ValueError, OSError) as exc:
            bad += 1
            if on_error:
                on_error(p, exc)
    for name in perturb or ():
        for p in frames[:: max(1, every)]:
            try:
                r = evaluate_frame(p, prof, name)
            except (ValueError, OSError):
                continue
            results.append(r)
    if not results:
        return {"groups": {}, "rejection": {}, "end_of_field": {}, "centroid_abs_err": {}}, [], bad
    return summarise(results), results, bad

