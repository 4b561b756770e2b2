"""Labelled datasets of rendered frames: condition presets, pose plans, partial harvests.

Used by ``wheatnav render``. Poses follow the project's harvest pattern: the robot starts at
the lower right corner heading west and goes clockwise inward, standing crop on its right.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
from shapely.geometry import box

from wheatnav.atomic import write_bytes_atomic, write_text_atomic
from wheatnav.camera.model import Pose2D

# Condition presets: named dotted overrides (applied in the order given).
PRESETS: dict[str, dict[str, object]] = {
    "weeds": {"weeds.patches": 10, "weeds.radius_m": 1.5, "weeds.in_gap": 0.8},
    "unripe": {"crop.unripe_patch": True, "crop.unripe_radius_m": 3.0, "crop.ripeness": 0.85},
    "straw": {"stubble.straw_cover": 0.8, "stubble.heaps": 30, "stubble.windrows": True},
    "stubble": {"stubble.precut_fraction": 0.5, "stubble.height_max_m": 0.25, "stubble.density": 0.7},
    "shadows": {"sun.time": "09:00", "sun.clouds": 0.0, "sun.haze": 0.1},
    "similar-soil": {"soil.similarity": 0.95, "soil.moisture": 0.0, "sun.time": "12:30",
                     "effects.noon_overexposure": 1.0},
    "morning": {"sun.time": "09:00"},
    "noon": {"sun.time": "12:15"},
    "evening": {"sun.time": "16:00"},
    "bund": {"field.gap_kind": "bund", "field.gap_m": 2.5},
    "no-neighbours": {"field.neighbour_north": "none", "field.neighbour_south": "none",
                      "field.neighbour_east": "none", "field.neighbour_west": "none"},
    "hazy": {"sun.haze": 0.9, "sun.clouds": 0.6},
    "lodged": {"crop.lodging_fraction": 0.25},
}


def preset_overrides(names: list[str]) -> dict[str, object]:
    """Merge the named presets; unknown name -> ValueError naming it and the known ones."""
    out: dict[str, object] = {}
    for n in names:
        if n not in PRESETS:
            raise ValueError(f"--preset {n!r}: unknown; known presets: {', '.join(PRESETS)}")
        out.update(PRESETS[n])
    return out


def harvest_rings(world, rings: int, swath_m: float = 1.0, start: int = 0) -> float:
    """Cut rounds ``start`` .. ``rings - 1`` (width ``swath_m``) from the field's outside; returns m^2 cut."""
    L, W = world.length_m, world.width_m
    total = 0.0
    for k in range(start, rings):
        a, b = k * swath_m, (k + 1) * swath_m
        if 2 * a >= min(L, W):
            break
        for poly in (box(a, a, L - a, b), box(a, a, b, W - a), box(a, W - b, L - a, W - a),
                     box(L - b, a, L - a, W - a)):
            total += world.cut(poly).area_cut_m2
    return total


@dataclass(frozen=True)
class PlannedFrame:
    """One frame to render: its name, the harvest stage (rings cut) and the pose."""

    name: str
    rings: int
    pose: Pose2D
    kind: str


def plan_frames(world, count: int, seed: int, swath_m: float = 1.0) -> list[PlannedFrame]:
    """Poses along the crop edge of each pass, approaching field ends, and facing the crop across.

    Frames are ordered by harvest stage (rings cut) so rendering can cut progressively.
    """
    rng = np.random.default_rng([int(seed), 0xDA7A])
    L, W = world.length_m, world.width_m
    max_rings = max(0, min(3, int(min(L, W) / (2 * swath_m)) - 1))
    out: list[PlannedFrame] = []
    kinds = ("along", "along", "end", "across", "along", "end")
    for i in range(count):
        rings = int(rng.integers(0, max_rings + 1)) if i >= max(1, count // 4) else 0
        kind = kinds[i % len(kinds)]
        side = int(rng.integers(0, 4)) if rings > 0 else 0
        a = rings * swath_m  # inset of the standing crop
        x0, x1, y0, y1 = a, L - a, a, W - a
        off = rng.uniform(0.2, 0.9)  # vehicle centre left of the edge
        yaw = math.radians(rng.normal(0, 6))
        if kind == "across":
            # in the gap or the stubble, facing the crop front squarely
            dist = rng.uniform(1.2, 6.0)
            if side == 0:
                pose = Pose2D(rng.uniform(x0 + 1, x1 - 1), y0 - dist, math.pi / 2 + yaw)
            elif side == 1:
                pose = Pose2D(x0 - dist, rng.uniform(y0 + 1, y1 - 1), yaw)
            elif side == 2:
                pose = Pose2D(rng.uniform(x0 + 1, x1 - 1), y1 + dist, -math.pi / 2 + yaw)
            else:
                pose = Pose2D(x1 + dist, rng.uniform(y0 + 1, y1 - 1), math.pi + yaw)
        else:
            # along the pass; 'end': the last 0.5-5 m of the pass
            span = (x1 - x0) if side in (0, 2) else (y1 - y0)
            if kind == "end":
                t = span - rng.uniform(0.5, 5.0)
            else:
                t = rng.uniform(0.0, max(0.1, span - 3.0))
            if side == 0:  # west along the south edge
                pose = Pose2D(x1 - t, y0 - off, math.pi + yaw)
            elif side == 1:  # north along the west edge
                pose = Pose2D(x0 - off, y0 + t, math.pi / 2 + yaw)
            elif side == 2:  # east along the north edge
                pose = Pose2D(x0 + t, y1 + off, yaw)
            else:  # south along the east edge
                pose = Pose2D(x1 + off, y1 - t, -math.pi / 2 + yaw)
        out.append(PlannedFrame(f"{i:05d}_{kind}_r{rings}", rings, pose, kind))
    out.sort(key=lambda f: (f.rings, f.name))
    return out


def write_dataset(scn, out_dir: str | Path, count: int, image_format: str = "jpg",
                  log=print) -> int:
    """Render ``count`` labelled frames into ``out_dir``; returns the number written.

    Files per frame: ``<name>.jpg|png`` (BGR image), ``<name>_mask.png`` (0/255),
    ``<name>_classes.png`` (class ids), ``<name>.json`` (labels + camera); plus ``dataset.json``.
    """
    from wheatnav.sim.render import Renderer
    from wheatnav.sim.world import CLASS_NAMES, World

    if image_format not in ("jpg", "png"):
        raise ValueError(f"--format {image_format!r}: must be jpg or png")
    world = World.from_scenario(scn)
    renderer = Renderer(world, scn)
    plan = plan_frames(world, count, scn.seed)
    out_dir = Path(out_dir)
    index = []
    rings_done = 0
    for i, fr in enumerate(plan):
        if fr.rings > rings_done:
            # cut the outer rounds incrementally (rings never decrease in the sorted plan)
            harvest_rings(world, fr.rings, 1.0, start=rings_done)
            rings_done = fr.rings
        res = renderer.render(fr.pose, frame_index=i)
        if image_format == "jpg" and res.jpeg is not None:
            ok, buf = True, np.frombuffer(res.jpeg, np.uint8)  # the camera's own JPEG, as is
        elif image_format == "jpg":
            ok, buf = cv2.imencode(".jpg", res.image, [cv2.IMWRITE_JPEG_QUALITY, 95])
        else:
            ok, buf = cv2.imencode(".png", res.image)
        ok_m, mbuf = cv2.imencode(".png", res.mask)
        ok_c, cbuf = cv2.imencode(".png", res.classes)
        if not (ok and ok_m and ok_c):  # pragma: no cover
            raise ValueError(f"frame {fr.name}: image encoding failed")
        write_bytes_atomic(out_dir / f"{fr.name}.{image_format}", buf.tobytes())
        write_bytes_atomic(out_dir / f"{fr.name}_mask.png", mbuf.tobytes())
        write_bytes_atomic(out_dir / f"{fr.name}_classes.png", cbuf.tobytes())
        labels = dict(res.labels)
        labels.update(name=fr.name, kind=fr.kind, rings_cut=fr.rings, frame_index=i,
                      crop_fraction=float((res.mask > 0).mean()))
        write_text_atomic(out_dir / f"{fr.name}.json", json.dumps(labels, indent=1, sort_keys=True))
        index.append({"name": fr.name, "image": f"{fr.name}.{image_format}", "kind": fr.kind})
        if log:
            log(f"{fr.name}: crop {labels['crop_fraction']:.2f}, front {labels['crop_front_distance_m']}")
    write_text_atomic(out_dir / "dataset.json", json.dumps(
        {"scenario": scn.to_dict(), "classes": list(CLASS_NAMES), "frames": index}, indent=1, sort_keys=True))
    return len(plan)
