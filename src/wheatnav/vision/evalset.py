"""Vision evaluation sets: rendered frames along the crop edge with end-of-field labels.

``wheatnav evaluate --make-set DIR`` writes one folder per condition (the renderer's presets
plus the eight hours 09:00-16:00), in the layout of ``wheatnav render`` (``<stem>.png``,
``<stem>_mask.png``, ``<stem>_classes.png`` and ``<stem>.json`` with the labels), adding to each
frame's JSON:

- ``end_of_field``: the standing crop along the cut/uncut edge (0.3 m inside it) ends less
  than 1.5 m ahead of the camera - the single-frame cue of the API contract;
- ``conditions`` (the folder's condition) and ``class_codes`` (code per class name).

Poses: the harvester drives along the edge of the standing crop with the crop on its right
(camera 0.5 +- 0.12 m left of the edge, heading +- 4 deg), 40 % of them in the last 1.5 m of
the pass; for the unripe condition half of the frames face the unripe patch.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import cv2
import numpy as np

from wheatnav.atomic import write_bytes_atomic, write_text_atomic
from wheatnav.camera import Pose2D

TIMES = ("09:00", "10:00", "11:00", "12:00", "13:00", "14:00", "15:00", "16:00")
CONDITIONS = ("weeds", "unripe", "straw", "stubble", "shadows", "similar-soil")
END_DISTANCE_M = 1.5


def _png(img) -> bytes:
    ok, buf = cv2.imencode(".png", img)
    if not ok:  # pragma: no cover
        raise OSError("PNG encoding failed")
    return buf.tobytes()


def _standing_run_end(world, x, y, heading, lateral_m):
    """Distance from (x, y) along the heading, offset ``lateral_m`` (+ left), to where the
    standing crop ends; 0.0 when it has already ended, None when there is none ahead."""
    geo = world.geometry
    ch, sh = math.cos(heading), math.sin(heading)
    ds = np.arange(0.0, 30.0, geo.cell_m / 2)
    px = x + ds * ch - lateral_m * sh
    py = y + ds * sh + lateral_m * ch
    r, c = geo.world_to_grid(px, py)
    ok = (r >= 0) & (r < geo.rows) & (c >= 0) & (c < geo.cols)
    st = world.standing[np.clip(r, 0, geo.rows - 1), np.clip(c, 0, geo.cols - 1)] & ok
    if not st[:3].any():
        i = np.flatnonzero(st)
        return 0.0 if i.size == 0 or ds[i[0]] > END_DISTANCE_M else None
    rest = np.flatnonzero(~st)
    rest = rest[rest > 0]
    return float(ds[rest[0]]) if rest.size else 99.0


def make_eval_set(out_dir: str | Path, seed: int = 0, frames_per_world: int = 8, worlds: int = 2,
                  log=print) -> int:
    """Render the evaluation set into ``out_dir``; returns the number of frames."""
    from wheatnav.sim.dataset import PRESETS
    from wheatnav.sim.render import Renderer
    from wheatnav.sim.scenario import load_scenario
    from wheatnav.sim.world import CLASS_NAMES, World

    out_dir = Path(out_dir)
    codes = {n: i for i, n in enumerate(CLASS_NAMES)}
    groups = [(f"time_{t.replace(':', '')}", {"sun.time": t}) for t in TIMES]
    groups += [(c, dict(PRESETS[c])) for c in CONDITIONS]
    n = 0
    for gi, (gname, ov) in enumerate(groups):
        for w in range(worlds):
            wseed = seed + 100 * gi + w
            rng = np.random.default_rng(wseed)
            o = {"seed": wseed, **ov}
            o.setdefault("stubble.precut_fraction", float(rng.choice([0.0, 0.2, 0.3])))
            o["sun.north_deg"] = float(rng.uniform(-180, 180))
            scn = load_scenario(None, o)
            world = World.from_scenario(scn)
            ren = Renderer(world, scn)
            cam = scn.camera_model()
            L, W = scn.field.length_m, scn.field.width_m
            edge_y = W * float(o["stubble.precut_fraction"])
            unripe = np.argwhere(world.cls == codes.get("unripe", -1))
            for f in range(frames_per_world):
                if gname == "unripe" and f % 2 == 0 and unripe.size:
                    uy, ux = unripe.mean(axis=0)
                    ux, uy = world.grid_to_world(uy, ux)
                    ang, dd = rng.uniform(0, 2 * math.pi), rng.uniform(2.0, 4.0)
                    cx, cy = float(ux) + dd * math.cos(ang), float(uy) + dd * math.sin(ang)
                    hd = math.atan2(float(uy) - cy, float(ux) - cx) + rng.normal(0, 0.2)
                else:
                    near = rng.random() < 0.4
                    xc = rng.uniform(0.2, END_DISTANCE_M) if near else rng.uniform(END_DISTANCE_M, L - 1.0)
                    cx, cy = xc, edge_y - 0.5 + rng.normal(0, 0.12)
                    hd = math.pi + math.radians(rng.normal(0, 4))
                pose = Pose2D(cx - cam.forward_m * math.cos(hd), cy - cam.forward_m * math.sin(hd), hd)
                res = ren.render(pose, frame_index=f)
                lab = dict(res.labels)
                el = lab.get("edge_lateral_m")
                cpos = cam.position_world(pose)
                run_end = _standing_run_end(world, cpos[0], cpos[1], hd, (el - 0.3) if el is not None else -0.8)
                lab.update(end_of_field=bool(run_end is not None and run_end < END_DISTANCE_M),
                           crop_end_along_edge_m=run_end, conditions=[gname], overrides=o, class_codes=codes)
                stem = out_dir / gname / f"{gname}_{wseed:04d}_{f:02d}"
                write_bytes_atomic(f"{stem}.png", _png(res.image))
                write_bytes_atomic(f"{stem}_mask.png", _png(res.mask))
                write_bytes_atomic(f"{stem}_classes.png", _png(res.classes))
                write_text_atomic(f"{stem}.json", json.dumps(lab, default=float))
                n += 1
            if log:
                log(f"{gname} world {wseed}: {frames_per_world} frames")
    return n
