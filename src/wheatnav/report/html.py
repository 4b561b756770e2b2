"""Report folder of one simulated harvest: ``index.html``, PNG figures and ``metrics.json``.

Figures are drawn with OpenCV and numpy (no plotting library): a top-down coverage map
(harvested once / cut twice / missed, with the trajectory), line plots of steering and lateral
error over time, and the paper's three-panel vision figure (original, colour-segmented and
thresholded, vertical lines) at each end-of-field event. Every file is written atomically.
"""

from __future__ import annotations

import html
import json
import math
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from wheatnav.atomic import write_bytes_atomic, write_text_atomic

# BGR colours of the coverage map classes.
COLOURS = {
    "outside": (235, 235, 235),
    "not_crop": (170, 200, 170),  # field cells that were never ripe crop (weeds, unripe, bare)
    "harvested": (80, 190, 240),  # cut once
    "double": (40, 110, 230),  # cut twice or more
    "missed": (40, 40, 200),  # ripe crop left standing
}


def coverage_classes(initial_standing: np.ndarray, standing: np.ndarray, cut_count: np.ndarray,
                     field_mask: np.ndarray) -> np.ndarray:
    """Per-cell class codes, shape like the grids, uint8.

    0 outside the field, 1 field but never ripe crop, 2 harvested once, 3 cut twice or more,
    4 ripe crop missed.
    """
    if not (initial_standing.shape == standing.shape == cut_count.shape == field_mask.shape):
        raise ValueError("coverage grids must share one shape")
    out = np.zeros(standing.shape, np.uint8)
    out[field_mask] = 1
    crop = initial_standing.astype(bool)
    out[crop & (cut_count == 1)] = 2
    out[crop & (cut_count >= 2)] = 3
    out[crop & standing.astype(bool)] = 4
    return out


def coverage_image(classes: np.ndarray, geometry, trajectory_xy: np.ndarray | None = None,
                   field_wh: tuple[float, float] | None = None, margin_m: float = 1.0,
                   px_per_m: float = 30.0) -> np.ndarray:
    """Top-down coverage map (north up), BGR uint8.

    Parameters
    ----------
    classes : ndarray (rows, cols) uint8
        From `coverage_classes` (row = y south to north, col = x).
    geometry : GridGeometry
        ``x0_m, y0_m, cell_m`` of the grid.
    trajectory_xy : ndarray (N, 2), optional
        Path to draw (world metres), e.g. the cutter bar centre.
    field_wh : (length_m, width_m), optional
        Crop the map to the field plus ``margin_m``.
    """
    lut = np.array([COLOURS["outside"], COLOURS["not_crop"], COLOURS["harvested"], COLOURS["double"],
                    COLOURS["missed"]], np.uint8)
    c = geometry.cell_m
    if field_wh is not None:
        L, W = field_wh
        r0, c0 = geometry.world_to_grid(-margin_m, -margin_m)
        r1, c1 = geometry.world_to_grid(L + margin_m, W + margin_m)
        r0, c0 = max(int(r0), 0), max(int(c0), 0)
        r1, c1 = min(int(r1), classes.shape[0]), min(int(c1), classes.shape[1])
    else:
        r0, c0, r1, c1 = 0, 0, classes.shape[0], classes.shape[1]
    sub = classes[r0:r1, c0:c1]
    img = lut[sub]
    scale = px_per_m * c
    h = max(int(round(sub.shape[0] * scale)), 1)
    w = max(int(round(sub.shape[1] * scale)), 1)
    # Missed cells are rare and thin: max-pool them so they stay visible when shrinking.
    img = cv2.resize(img, (w, h), interpolation=cv2.INTER_AREA)
    missed = (sub == 4).astype(np.uint8) * 255
    if missed.any():
        k = max(int(round(1.0 / scale)), 1)
        missed = cv2.dilate(missed, np.ones((k, k), np.uint8))
        mm = cv2.resize(missed, (w, h), interpolation=cv2.INTER_AREA) > 40
        img[mm] = COLOURS["missed"]
    img = np.ascontiguousarray(img[::-1])  # north up
    if trajectory_xy is not None and len(trajectory_xy) > 1:
        x0 = geometry.x0_m + c0 * c
        y0 = geometry.y0_m + r0 * c
        px = (np.asarray(trajectory_xy)[:, 0] - x0) * px_per_m
        py = h - (np.asarray(trajectory_xy)[:, 1] - y0) * px_per_m
        pts = np.stack([px, py], axis=1).round().astype(np.int32).reshape(-1, 1, 2)
        cv2.polylines(img, [pts], False, (60, 60, 60), 1, cv2.LINE_AA)
    if field_wh is not None:
        L, W = field_wh
        x0 = geometry.x0_m + c0 * c
        y0 = geometry.y0_m + r0 * c
        p1 = (int(round((0 - x0) * px_per_m)), int(round(h - (W - y0) * px_per_m)))
        p2 = (int(round((L - x0) * px_per_m)), int(round(h - (0 - y0) * px_per_m)))
        cv2.rectangle(img, p1, p2, (0, 0, 0), 1)
    return img


def line_plot_png(series: list[tuple[np.ndarray, np.ndarray, tuple[int, int, int], str]], *,
                  title: str, xlabel: str, ylabel: str, size: tuple[int, int] = (900, 260),
                  hlines: tuple[float, ...] = (), ylim: tuple[float, float] | None = None) -> np.ndarray:
    """A simple line plot, BGR uint8 image of ``size`` (width, height).

    Parameters
    ----------
    series : list of (x, y, bgr colour, label)
    hlines : y values drawn as thin grey reference lines
    ylim : fixed y range; default from the data
    """
    w, h = size
    img = np.full((h, w, 3), 255, np.uint8)
    left, right, top, bottom = 60, 10, 24, 30
    xs = [np.asarray(s[0], float) for s in series if len(s[0])]
    ys = [np.asarray(s[1], float) for s in series if len(s[1])]
    cv2.putText(img, title, (left, 16), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (0, 0, 0), 1, cv2.LINE_AA)
    if not xs:
        cv2.putText(img, "no data", (w // 2 - 30, h // 2), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (0, 0, 0), 1)
        return img
    xmin = min(float(np.nanmin(x)) for x in xs)
    xmax = max(float(np.nanmax(x)) for x in xs)
    if ylim is None:
        allv = np.concatenate([y[np.isfinite(y)] for y in ys] + [np.asarray(hlines, float)])
        ymin, ymax = (float(allv.min()), float(allv.max())) if allv.size else (-1.0, 1.0)
    else:
        ymin, ymax = ylim
    if ymax - ymin < 1e-9:
        ymin, ymax = ymin - 1, ymax + 1
    if xmax - xmin < 1e-9:
        xmax = xmin + 1

    def tx(v):
        return left + (np.asarray(v) - xmin) / (xmax - xmin) * (w - left - right)

    def ty(v):
        return top + (ymax - np.clip(np.asarray(v), ymin, ymax)) / (ymax - ymin) * (h - top - bottom)

    cv2.rectangle(img, (left, top), (w - right, h - bottom), (0, 0, 0), 1)
    for yv in hlines:
        yy = int(round(float(ty(yv))))
        cv2.line(img, (left, yy), (w - right, yy), (190, 190, 190), 1)
    for k in range(5):
        v = ymin + (ymax - ymin) * k / 4
        yy = int(round(float(ty(v))))
        cv2.putText(img, f"{v:.3g}", (4, yy + 4), cv2.FONT_HERSHEY_SIMPLEX, 0.35, (0, 0, 0), 1, cv2.LINE_AA)
        v = xmin + (xmax - xmin) * k / 4
        xx = int(round(float(tx(v))))
        cv2.putText(img, f"{v:.4g}", (xx - 10, h - bottom + 14), cv2.FONT_HERSHEY_SIMPLEX, 0.35,
                    (0, 0, 0), 1, cv2.LINE_AA)
    cv2.putText(img, xlabel, (w // 2 - 20, h - 4), cv2.FONT_HERSHEY_SIMPLEX, 0.38, (0, 0, 0), 1, cv2.LINE_AA)
    cv2.putText(img, ylabel, (left + 4, top + 12), cv2.FONT_HERSHEY_SIMPLEX, 0.38, (0, 0, 0), 1, cv2.LINE_AA)
    lx = w - right - 150
    for i, (x, y, colour, label) in enumerate(series):
        x = np.asarray(x, float)
        y = np.asarray(y, float)
        ok = np.isfinite(x) & np.isfinite(y)
        if ok.sum() >= 2:
            # Break the line at gaps (missing samples between runs).
            pts = np.stack([tx(x[ok]), ty(y[ok])], axis=1).round().astype(np.int32)
            gaps = np.nonzero(np.diff(x[ok]) > 5 * np.median(np.diff(x[ok])) + 1e-9)[0]
            for seg in np.split(pts, gaps + 1):
                if len(seg) >= 2:
                    cv2.polylines(img, [seg.reshape(-1, 1, 2)], False, colour, 1, cv2.LINE_AA)
        cv2.line(img, (lx, top + 10 + 14 * i), (lx + 20, top + 10 + 14 * i), colour, 2)
        cv2.putText(img, label, (lx + 24, top + 14 + 14 * i), cv2.FONT_HERSHEY_SIMPLEX, 0.35, (0, 0, 0), 1,
                    cv2.LINE_AA)
    return img


def three_panel(original: np.ndarray, segmented: np.ndarray | None, lines: np.ndarray | None,
                caption: str = "") -> np.ndarray:
    """Paper Fig. 4 layout: original | colour-segmented + thresholded | vertical lines (BGR)."""
    h, w = original.shape[:2]

    def as_bgr(img):
        if img is None:
            return np.full((h, w, 3), 127, np.uint8)
        img = np.asarray(img)
        if img.dtype != np.uint8:
            img = np.clip(img * (255.0 if img.max() <= 1.0 else 1.0), 0, 255).astype(np.uint8)
        if img.ndim == 2:
            img = cv2.cvtColor(img, cv2.COLOR_GRAY2BGR)
        if img.shape[:2] != (h, w):
            img = cv2.resize(img, (w, h), interpolation=cv2.INTER_NEAREST)
        return img

    panels = [as_bgr(original), as_bgr(segmented), as_bgr(lines)]
    labels = ["(a) original", "(b) colour segmentation + threshold", "(c) vertical lines"]
    out = []
    for p, lab in zip(panels, labels, strict=True):
        p = p.copy()
        cv2.putText(p, lab, (6, 18), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (0, 0, 0), 3, cv2.LINE_AA)
        cv2.putText(p, lab, (6, 18), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (255, 255, 255), 1, cv2.LINE_AA)
        out.append(p)
    sep = np.full((h, 4, 3), 255, np.uint8)
    img = np.concatenate([out[0], sep, out[1], sep, out[2]], axis=1)
    if caption:
        bar = np.full((22, img.shape[1], 3), 255, np.uint8)
        cv2.putText(bar, caption, (6, 16), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (0, 0, 0), 1, cv2.LINE_AA)
        img = np.concatenate([img, bar], axis=0)
    return img


def _png(path: Path, img: np.ndarray) -> str:
    ok, buf = cv2.imencode(".png", img)
    if not ok:
        raise OSError(f"{path}: PNG encoding failed")
    write_bytes_atomic(path, buf.tobytes())
    return path.name


def _json_default(o: Any):
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    raise TypeError(f"not JSON serialisable: {type(o).__name__}")


def write_report(out_dir: str | Path, result, title: str = "wheatnav simulated harvest",
                 command: str = "") -> Path:
    """Write the report folder for a `wheatnav.sim.harness.SimResult`; returns ``index.html``.

    Files: ``index.html``, ``coverage.png``, ``steering.png``, ``lateral_error.png``,
    ``eof_<k>.png`` (one per end-of-field event with vision stages), ``metrics.json``,
    ``events.json`` (state transitions, end-of-field events, turns).
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    m = result.metrics
    world = result.world
    log = result.log
    vp = result.nav.vehicle
    classes = coverage_classes(result.initial_standing, world.standing, world.cut_count, result.field_mask)
    # Trajectory of the cutter bar's centre.
    h = log["heading"]
    bx = log["x"] + np.cos(h) * vp.cutter_forward_m - np.sin(h) * vp.cutter_left_m
    by = log["y"] + np.sin(h) * vp.cutter_forward_m + np.cos(h) * vp.cutter_left_m
    cov = coverage_image(classes, world.geometry, np.stack([bx, by], axis=1),
                         field_wh=(world.length_m, world.width_m), margin_m=world.gap_m)
    files = {"coverage": _png(out / "coverage.png", cov)}
    t = log["t"]
    files["steering"] = _png(out / "steering.png", line_plot_png(
        [(t, log["steer_cmd"], (200, 80, 0), "commanded"), (t, log["steer"], (0, 140, 0), "actual")],
        title="Front-wheel steering angle", xlabel="time (s)", ylabel="deg (+ left)", hlines=(0.0,)))
    lat_t = log.get("lat_t", np.zeros(0))
    lat = log.get("lat_err_m", np.zeros(0)) * 100.0
    est = log.get("lat_est_m", np.zeros(0)) * 100.0
    files["lateral"] = _png(out / "lateral_error.png", line_plot_png(
        [(lat_t, lat, (0, 0, 200), "true (bar to target)"), (lat_t, est, (160, 160, 160), "navigator estimate")],
        title="Lateral error of the cutter bar's outer end vs edge + overlap (following only)",
        xlabel="time (s)", ylabel="cm (+ = less overlap)", hlines=(-3.0, 0.0, 3.0),
        ylim=(-20.0, 20.0) if len(lat) and np.nanmax(np.abs(lat)) < 20 else None))
    eof_html = []
    for k, fig in enumerate(result.eof_figures):
        st = fig["stages"]
        ev = fig["event"]
        err = ev.get("truth_error_m")
        cap = (f"end of field {k + 1}: run {ev['run'] + 1}, cue {ev['reason']} ({ev['source']}), "
               f"error {err:+.2f} m" if err is not None else f"end of field {k + 1}: run {ev['run'] + 1}")
        seg = st.get("colour_mask", st.get("colour_candidates"))
        lines = st.get("stalks", st.get("mask"))
        name = _png(out / f"eof_{k + 1:02d}.png", three_panel(fig["original"], seg, lines, cap))
        eof_html.append(f'<figure><img src="{name}" width="960"><figcaption>{html.escape(cap)}</figcaption></figure>')
    write_text_atomic(out / "metrics.json", json.dumps(m, indent=2, default=_json_default) + "\n")
    events = {"transitions": result.nav.log.transitions, "end_of_field": result.nav.log.eof_events,
              "rejected_end_of_field_cues": result.nav.log.rejected_eof, "turns": result.nav.log.turns}
    write_text_atomic(out / "events.json", json.dumps(events, indent=1, default=_json_default) + "\n")
    rows = "\n".join(f"<tr><td>{html.escape(str(k))}</td><td>{html.escape(_fmt(v))}</td></tr>"
                     for k, v in m.items() if k != "boundary_violation_events")
    legend = " ".join(
        f'<span style="background:rgb({c[2]},{c[1]},{c[0]});padding:2px 8px;margin-right:6px">{n}</span>'
        for n, c in (("harvested", COLOURS["harvested"]), ("cut twice", COLOURS["double"]),
                     ("missed", COLOURS["missed"]), ("not crop", COLOURS["not_crop"])))
    scn = getattr(result, "scenario", None)
    scn_json = html.escape(json.dumps(scn.to_dict(), indent=1, default=str)) if scn is not None else ""
    page = f"""<!doctype html>
<html><head><meta charset="utf-8"><title>{html.escape(title)}</title>
<style>body{{font-family:sans-serif;max-width:1000px;margin:auto}} td{{padding:2px 10px}}
table{{border-collapse:collapse}} tr:nth-child(even){{background:#f2f2f2}} figure{{margin:10px 0}}</style>
</head><body>
<h1>{html.escape(title)}</h1>
<p>{html.escape(command)}</p>
<h2>Metrics</h2><table>{rows}</table>
<h2>Coverage</h2><p>{legend} (line: path of the cutter bar's centre)</p>
<img src="{files['coverage']}">
<h2>Steering</h2><img src="{files['steering']}">
<h2>Lateral error</h2><img src="{files['lateral']}">
<h2>Vision at each end-of-field event</h2>
{''.join(eof_html) if eof_html else '<p>(no vision stages recorded: ground-truth observer)</p>'}
<h2>Scenario</h2><pre>{scn_json}</pre>
<p>Files: metrics.json, events.json.</p>
</body></html>
"""
    return write_text_atomic(out / "index.html", page)


def _fmt(v: Any) -> str:
    if isinstance(v, float):
        return f"{v:.4g}" if math.isfinite(v) else str(v)
    if isinstance(v, list):
        return ", ".join(_fmt(x) for x in v)
    return str(v)
