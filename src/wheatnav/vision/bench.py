"""Vision speed: per-stage and total ms per frame beside one cv2.cvtColor(BGR2HSV) of the same frame.

``wheatnav bench vision [--frames N] [--json]``. One thread (``cv2.setNumThreads(1)``; the
compiled kernels are single-threaded, ``numba.set_num_threads(1)``), medians
over N frames (>= 200) of rendered scenes (``wheatnav.sim.render``; when the renderer is not
installed, synthetic stand/soil frames, reported as ``"frames_source": "synthetic"``).
The two are timed in turn (`_paired_medians_ms`), so that both see the same machine state.
The ratio ``pipeline_ms / cvtcolor_ms`` is the number to compare (target <= 4); the same
medians in thread CPU time (``*_cpu_ms``, ``ratio_cpu``) are printed beside them, as a check
on a shared machine, where preemption inflates wall times.
"""

from __future__ import annotations

import json
import statistics
import time

import cv2
import numba
import numpy as np

from wheatnav.camera import CameraModel
from wheatnav.vision import fast, stages
from wheatnav.vision.observe import observe
from wheatnav.vision.profile import load_profile

RESOLUTIONS = ((640, 480), (1280, 720))


def add_arguments(parser) -> None:
    parser.add_argument("--frames", type=int, default=240, help="frames timed per resolution (>= 200)")
    parser.add_argument("--scenes", type=int, default=8, help="distinct rendered frames cycled through")
    parser.add_argument("--profile", default=None, help="vision profile (file or embedded name)")
    parser.add_argument("--synthetic", action="store_true",
                        help="time synthetic stand/soil frames instead of rendered scenes (quick check)")
    parser.add_argument("--json", action="store_true", help="one JSON object per resolution")


def _synthetic_frames(width: int, height: int, n: int) -> list[np.ndarray]:
    rng = np.random.default_rng(7)
    out = []
    for k in range(n):
        img = np.empty((height, width, 3), np.uint8)
        img[:] = (95 + 5 * k % 20, 125, 155)
        img = cv2.add(img, rng.integers(0, 25, img.shape, dtype=np.uint8))
        img[: height // 8] = (230, 205, 170)
        x0 = int(width * (0.35 + 0.03 * k))
        stripes = (np.arange(width - x0) % 4 < 3)[None, :, None]
        img[height // 5 : height * 4 // 5, x0:] = np.where(stripes, (55, 175, 220), (40, 110, 150))
        out.append(img)
    return out


def _rendered_frames(width: int, height: int, n: int):
    """``n`` frames of one rendered field (poses from the renderer's dataset plan: along the
    edge, at field ends, facing the crop), at two sun times; None when no renderer."""
    try:
        from wheatnav.sim.dataset import plan_frames
        from wheatnav.sim.render import Renderer
        from wheatnav.sim.scenario import load_scenario
        from wheatnav.sim.world import World
    except ImportError:
        return None, None
    frames = []
    scn = load_scenario(None, {"seed": 7, "sun.time": "10:30", "camera.width": width, "camera.height": height})
    world = World.from_scenario(scn)
    cam = scn.camera_model()
    plan = [f for f in plan_frames(world, 4 * n, scn.seed) if f.rings == 0][:n]
    for k, t in enumerate(("10:30", "15:00")):
        sk = scn.with_overrides({"sun.time": t})
        r = Renderer(world, sk)
        for i, fr in enumerate(plan[k::2]):
            frames.append(r.render(fr.pose, cam, frame_index=i).image)
    return frames, cam


def _median_ms(fn, frames, n: int) -> float:
    return _medians_ms(fn, frames, n)[0]


def _paired_medians_ms(ref, fn, frames, n: int) -> tuple[float, float, float, float]:
    """Medians (wall ms, CPU ms) of ``ref`` and of ``fn``, called alternately.

    Timing the reference in its own loop before the pipeline let the two see different machine
    states: on this shared machine one cvtColor median moved 0.21-0.56 ms between runs minutes
    apart, and the ratio with it 3.9-11.8x. Called in turn, both see the same clock speed and
    neighbours. Neither gets a frame the other has just read (which would be in cache): call i
    times ``fn`` on frame i and ``ref`` on the frame half the cycle away, so each frame was last
    read by the other half a cycle before. Returns (ref_wall, ref_cpu, fn_wall, fn_cpu).
    """
    rw, rc, fw, fc = [], [], [], []
    k = len(frames)
    for i in range(n):
        _timed(ref, frames[(i + k // 2) % k], rw, rc)
        _timed(fn, frames[i % k], fw, fc)
    return (statistics.median(rw), statistics.median(rc), statistics.median(fw), statistics.median(fc))


def _medians_ms(fn, frames, n: int) -> tuple[float, float]:
    # medians of the wall time and of this thread's CPU time per call (the CPU time is what a
    # loaded, shared machine does not inflate by preempting the process)
    wall, cpu = [], []
    for i in range(n):
        _timed(fn, frames[i % len(frames)], wall, cpu)
    return statistics.median(wall), statistics.median(cpu)


def _timed(fn, frame, wall: list, cpu: list) -> None:
    # one call, its wall and thread CPU time in ms appended
    c0 = time.thread_time()
    t0 = time.perf_counter()
    fn(frame)
    wall.append((time.perf_counter() - t0) * 1e3)
    cpu.append((time.thread_time() - c0) * 1e3)


def bench_resolution(width: int, height: int, n: int, scenes: int, profile, synthetic: bool = False) -> dict:
    frames, cam, source = (None, None, "synthetic") if synthetic else (*_rendered_frames(width, height, scenes), "rendered")
    if not frames:
        frames, cam, source = _synthetic_frames(width, height, scenes), None, "synthetic"
    if cam is None:
        cam = CameraModel(width=width, height=height)
    prof = profile
    work_w = prof.region.work_width_px
    # warm caches (length limits, LUTs) so that the medians are steady-state frame costs
    for f in frames:
        observe(f, cam, prof)
    res: dict = {"width": width, "height": height, "frames": n, "frames_source": source}
    # the reference and the pipeline alternately, frame by frame (`_paired_medians_ms`)
    (res["cvtcolor_ms"], res["cvtcolor_cpu_ms"], res["pipeline_ms"],
     res["pipeline_cpu_ms"]) = _paired_medians_ms(lambda f: cv2.cvtColor(f, cv2.COLOR_BGR2HSV),
                                                  lambda f: observe(f, cam, prof), frames, n)
    # per stage, on the stage's own input from the previous stage, with the functions observe()
    # runs (the compiled fast path of `wheatnav.vision.fast`)
    works = [fast.bgr_to_work(f, work_w) for f in frames]
    hsvs = [stages.bgr_to_hsv(w) for w in works]
    cols = [fast.colour_mask(h, prof.colour, None, w)[0] for h, w in zip(hsvs, works, strict=True)]
    limits = stages.length_limits_px(cam, works[0].shape[0], works[0].shape[1], prof.lines)
    lines = [fast.banded_vertical_lines(c, limits, prof.lines.tilt_deg, prof.lines.gap_px) for c in cols]
    lp = prof.lines
    stalks = [fast.textured_stalks(s, h, lp.min_contrast, lp.contrast_window_px) for s, h in zip(lines, hsvs, strict=True)]
    scale = works[0].shape[1] / width
    regions = [fast.stand_region(c, s, prof.region, scale, None, limits) for c, s in zip(cols, stalks, strict=True)]
    from wheatnav.vision.observe import _measure
    masks = [stages.work_to_input(r, height, width) for r in regions]
    idx = {id(f): i for i, f in enumerate(frames)}
    st = {}
    st["resample"] = _median_ms(lambda f: fast.bgr_to_work(f, work_w), frames, n)
    st["hsv"] = _median_ms(lambda f: stages.bgr_to_hsv(works[idx[id(f)]]), frames, n)
    st["colour"] = _median_ms(
        lambda f: fast.colour_mask(hsvs[idx[id(f)]], prof.colour, None, works[idx[id(f)]]), frames, n)
    st["lines"] = _median_ms(
        lambda f: fast.banded_vertical_lines(cols[idx[id(f)]], limits, prof.lines.tilt_deg, prof.lines.gap_px), frames, n)
    st["shadow"] = _median_ms(
        lambda f: fast.textured_stalks(lines[idx[id(f)]], hsvs[idx[id(f)]], lp.min_contrast, lp.contrast_window_px), frames, n)
    st["region"] = _median_ms(
        lambda f: fast.stand_region(cols[idx[id(f)]], stalks[idx[id(f)]], prof.region, scale, None, limits), frames, n)
    st["upscale"] = _median_ms(lambda f: fast.work_to_input(regions[idx[id(f)]], height, width), frames, n)
    st["measure"] = _median_ms(lambda f: _measure(masks[idx[id(f)]], regions[idx[id(f)]], cam, prof, 0.0), frames, n)
    res["stages_ms"] = {k: round(v, 4) for k, v in st.items()}
    res["ratio"] = res["pipeline_ms"] / res["cvtcolor_ms"]
    res["ratio_cpu"] = res["pipeline_cpu_ms"] / res["cvtcolor_cpu_ms"]
    res["fps"] = 1000.0 / res["pipeline_ms"]
    for k in ("cvtcolor_ms", "pipeline_ms", "ratio", "fps", "cvtcolor_cpu_ms", "pipeline_cpu_ms", "ratio_cpu"):
        res[k] = round(res[k], 4)
    return res


def run(args) -> int:
    if args.frames < 1:
        raise ValueError(f"--frames={args.frames}: must be >= 1")
    if args.scenes < 1:
        raise ValueError(f"--scenes={args.scenes}: must be >= 1")
    cv2.setNumThreads(1)
    # the compiled kernels are single-threaded; say so for numba's own pool as well
    numba.set_num_threads(1)
    prof = load_profile(args.profile)
    for w, h in RESOLUTIONS:
        r = bench_resolution(w, h, args.frames, args.scenes, prof, args.synthetic)
        if args.json:
            print(json.dumps(r), flush=True)
        else:
            stages_txt = "  ".join(f"{k} {v:.3f}" for k, v in r["stages_ms"].items())
            print(f"{w}x{h} ({r['frames_source']}, median of {r['frames']}): pipeline {r['pipeline_ms']:.3f} ms "
                  f"= {r['ratio']:.2f} x cvtColor(BGR2HSV) {r['cvtcolor_ms']:.3f} ms, {r['fps']:.0f} fps; "
                  f"thread CPU time {r['pipeline_cpu_ms']:.3f} ms = {r['ratio_cpu']:.2f} x {r['cvtcolor_cpu_ms']:.3f} ms",
                  flush=True)
            print(f"    stages ms: {stages_txt}", flush=True)
    return 0
