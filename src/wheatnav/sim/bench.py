"""Renderer speed: median frames per second on one core at 640x480 and 1280x720.

Each frame's time is divided by the time of a reference pass over the same frame measured in
the same run (``cv2.cvtColor`` BGR->HSV plus a float32 per-pixel scale), so the ratio is
comparable across machines; the fps figure is this machine's.
"""

from __future__ import annotations

import json
import math
import statistics
import time


def add_arguments(p) -> None:
    p.add_argument("--frames", type=int, default=120, help="frames per resolution (>= 100 for the report)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--sizes", default="640x480,1280x720", help="comma-separated WxH list")


def measure(frames: int = 120, sizes=((640, 480), (1280, 720)), cut: bool = True) -> dict:
    """Render ``frames`` frames per size along the south edge while cutting; returns timings."""
    import cv2
    import numpy as np

    from wheatnav.camera.model import Pose2D
    from wheatnav.sim.render import Renderer
    from wheatnav.sim.scenario import load_scenario
    from wheatnav.sim.world import World

    cv2.setNumThreads(1)
    scn = load_scenario()
    out = {"frames": frames, "threads": 1, "results": []}
    for w, h in sizes:
        world = World.from_scenario(scn)
        r = Renderer(world, scn)
        cam = scn.camera_model().scaled(w, h)
        L = world.length_m
        times, refs = [], []
        for i in range(frames + 3):
            x = L - 0.5 - (L - 2.0) * (i / (frames + 3))
            pose = Pose2D(x, -0.4, math.pi + 0.03 * math.sin(i * 0.2))
            if cut:
                world.cut(np.array([[x, 0.0], [x + 0.2, 0.0], [x + 0.2, 0.9], [x, 0.9]]))
            t0 = time.perf_counter()
            res = r.render(pose, cam, speed_mps=1.0, frame_index=i)
            t1 = time.perf_counter()
            hsv = cv2.cvtColor(res.image, cv2.COLOR_BGR2HSV)
            _ = hsv.astype(np.float32) * np.float32(1.0 / 255.0)
            t2 = time.perf_counter()
            if i >= 3:  # warm-up frames build per-camera tables
                times.append(t1 - t0)
                refs.append(t2 - t1)
        med = statistics.median(times)
        ref = statistics.median(refs)
        out["results"].append({"size": f"{w}x{h}", "median_ms": med * 1e3, "fps": 1.0 / med,
                               "reference_ms": ref * 1e3, "ratio_to_reference": med / ref})
    return out


def run(args) -> int:
    sizes = []
    for item in args.sizes.split(","):
        try:
            w, h = (int(v) for v in item.lower().split("x"))
        except ValueError:
            raise ValueError(f"--sizes {item!r}: expected WxH, e.g. 640x480") from None
        sizes.append((w, h))
    if args.frames < 1:
        raise ValueError(f"--frames {args.frames}: must be >= 1")
    res = measure(args.frames, sizes)
    if args.json:
        print(json.dumps(res))
        return 0
    for r in res["results"]:
        print(f"render {r['size']}: median {r['median_ms']:.1f} ms/frame = {r['fps']:.1f} fps on one core; "
              f"{r['ratio_to_reference']:.1f}x the time of cvtColor(BGR2HSV)+float pass "
              f"({r['reference_ms']:.2f} ms) on the same frame; {res['frames']} frames")
    return 0
