"""Example frames for the documentation: ``python -m wheatnav.sim.gallery [OUT_DIR]``.

Writes photo-like views (camera 1.5 m high, 12 deg down) at 09:00, 12:00 and 16:00, a view
approaching the end of a pass (crop on the right ends, the neighbour's field beyond the gap
looks shorter), and the robot camera's view (1.4 m, 30 deg down) beside its ground-truth mask.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import cv2
import numpy as np

from wheatnav.atomic import write_bytes_atomic
from wheatnav.camera.model import Pose2D
from wheatnav.sim.dataset import harvest_rings
from wheatnav.sim.render import Renderer
from wheatnav.sim.scenario import load_scenario
from wheatnav.sim.world import World

PHOTO = {"camera.pitch_deg": 12.0, "camera.height_m": 1.5, "camera.hfov_deg": 66.0}


def _jpg(path: Path, img: np.ndarray) -> None:
    ok, buf = cv2.imencode(".jpg", img, [cv2.IMWRITE_JPEG_QUALITY, 90])
    if not ok:  # pragma: no cover
        raise ValueError(f"{path}: JPEG encoding failed")
    write_bytes_atomic(path, buf.tobytes())


def make_gallery(out_dir: str | Path, seed: int = 2) -> list[Path]:
    """Render the documentation frames into ``out_dir``; returns the files written."""
    out = Path(out_dir)
    written = []
    for tm, pose in (("09:00", Pose2D(18.5, 0.35, math.pi - 0.12)), ("12:00", Pose2D(17.0, 0.5, math.pi - 0.05)),
                     ("16:00", Pose2D(11.0, -1.6, math.pi / 2 + 0.35))):
        scn = load_scenario(overrides={**PHOTO, "sun.time": tm, "seed": seed})
        world = World.from_scenario(scn)
        harvest_rings(world, 1, 1.0)
        res = Renderer(world, scn).render(pose)
        p = out / f"photo_{tm.replace(':', '')}.jpg"
        _jpg(p, res.image)
        written.append(p)
    # approaching the end of a pass: second round, heading west, 2.6 m before the west edge
    scn = load_scenario(overrides={**PHOTO, "sun.time": "10:30", "seed": seed + 1,
                                   "camera.pitch_deg": 16.0})
    world = World.from_scenario(scn)
    harvest_rings(world, 1, 1.0)
    world.cut(np.array([[1.0, 1.0], [19.0, 1.0], [19.0, 2.0], [1.0, 2.0]]))
    res = Renderer(world, scn).render(Pose2D(3.6, 1.45, math.pi))
    p = out / "field_end.jpg"
    _jpg(p, res.image)
    written.append(p)
    # the robot's own camera and the ground-truth mask
    scn = load_scenario(overrides={"sun.time": "11:00", "seed": seed})
    world = World.from_scenario(scn)
    harvest_rings(world, 1, 1.0)
    res = Renderer(world, scn).render(Pose2D(14.0, 0.45, math.pi))
    both = np.concatenate([res.image, cv2.cvtColor(res.mask, cv2.COLOR_GRAY2BGR)], axis=1)
    p = out / "robot_view_mask.jpg"
    _jpg(p, both)
    written.append(p)
    return written


if __name__ == "__main__":
    for f in make_gallery(sys.argv[1] if len(sys.argv) > 1 else "docs/images"):
        print(f)
