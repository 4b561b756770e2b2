"""Real harvester GNSS tracks: in-field/road split, field boundaries, worked area.

For each track (CSV: lon, lat, time, speed_kmh, heading_deg, alt, device_id, label):

1. Positions go to local ENU metres about the track's first point.
2. **Classifier** (ours, no learning from the labels), two stages. Stage 1: a point is
   in a field when many *other passes* of the track lie near it -- a harvester combs a
   field in parallel swaths, a road is passed once or twice. Density = moving points
   within ``radius_m`` whose time differs by more than ``exclude_s`` (so standing still
   or crawling along a road does not count), plus a heading-reversal count (swath ends)
   in a time window, no long hops, not at road speed; a majority filter over
   ``smooth_n`` points removes isolated flips. Stage 2: fields are inferred from the
   stage-1 points (step 3) and a point is in a field when it lies in one.
3. **Fields**: in-field points are clustered by spatial connectivity (union of discs of
   ``cluster_m``), each cluster with enough points becomes a field; its boundary is the
   buffered-track polygon (closing: buffer out then in), its area the worked area.
4. **Position estimate replay**: the track runs through `PositionFilter` with the
   recorded speed and the steering implied by the heading rate; every ``outage_every_s``
   the GPS is dropped for ``outage_s`` and the prediction error at the end of the
   outage is measured against the real fix.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import shapely
from shapely.geometry import MultiPolygon

from wheatnav.field.enu import Origin, geodetic_to_enu
from wheatnav.gps.fusion import FusionParams, PositionFilter, track_deg_to_heading_rad


@dataclass(frozen=True)
class TrackParams:
    """Classifier and field-inference parameters (metres, seconds, km/h)."""

    radius_m: float = 8.0
    exclude_s: float = 300.0
    min_density: int = 6
    reversal_window_s: float = 300.0
    max_field_speed_kmh: float = 12.0
    min_moving_kmh: float = 1.0
    max_field_step_m: float = 15.0
    inside_margin_m: float = 1.5
    min_field_half_width_m: float = 3.0
    smooth_n: int = 15
    cluster_m: float = 6.0
    swath_m: float = 2.5
    min_field_points: int = 60
    min_field_area_m2: float = 800.0
    wheelbase_m: float = 3.0
    outage_s: float = 10.0
    outage_every_s: float = 120.0
    replay_speed_sigma_frac: float = 0.1
    replay_steering_sigma_deg: float = 5.0
    replay_heading_noise: float = 0.05


@dataclass
class Track:
    name: str
    t_s: np.ndarray  # seconds since the first point
    lat: np.ndarray
    lon: np.ndarray
    speed_kmh: np.ndarray
    heading_deg: np.ndarray
    label: np.ndarray  # 1 field, 0 road (-1 missing)
    xy: np.ndarray = field(default=None)  # (N, 2) ENU metres


def load_track(path: str | Path) -> Track:
    """Read one CSV track; rows with unreadable numbers or a position that is no WGS84
    position (NaN, inf, beyond +-90/+-180 deg) are skipped. A file that is not UTF-8 CSV
    raises ValueError naming it."""
    path = Path(path)
    cols: dict[str, list] = {k: [] for k in ("t", "lat", "lon", "speed", "heading", "label")}
    try:
        with open(path, newline="", encoding="utf-8") as fh:
            for r in csv.DictReader(fh):
                try:
                    # "2021/06/05 12:00:01" -> numpy datetime64 (10x faster than strptime)
                    t = np.datetime64(r["time"].strip().replace("/", "-").replace(" ", "T"), "s")
                    row = (t, float(r["lat"]), float(r["lon"]), float(r.get("speed_kmh") or 0.0),
                           float(r.get("heading_deg") or 0.0),
                           int(r["label"]) if r.get("label", "").strip() in ("0", "1") else -1)
                except (KeyError, ValueError, TypeError, AttributeError):
                    continue
                # one junk row (an infinite longitude) became the origin and failed the whole track
                if not (abs(row[1]) <= 90.0 and abs(row[2]) <= 180.0 and math.isfinite(row[3])
                        and math.isfinite(row[4])):
                    continue
                for k, v in zip(cols, row, strict=True):
                    cols[k].append(v)
    except (UnicodeDecodeError, csv.Error) as exc:
        raise ValueError(f"{path}: not a UTF-8 CSV track ({exc})") from None
    if len(cols["t"]) < 2:
        raise ValueError(f"{path}: fewer than 2 readable track points")
    t_abs = np.asarray(cols["t"], dtype="datetime64[s]").astype(np.int64).astype(float)
    order = np.argsort(t_abs, kind="stable")
    a = np.column_stack([t_abs, cols["lat"], cols["lon"], cols["speed"], cols["heading"], cols["label"]])[order]
    tr = Track(path.stem, a[:, 0] - a[0, 0], a[:, 1], a[:, 2], a[:, 3], a[:, 4], a[:, 5].astype(int))
    origin = Origin(float(a[0, 1]), float(a[0, 2]))
    e, n, _ = geodetic_to_enu(tr.lat, tr.lon, None, origin)
    tr.xy = np.column_stack([e, n])
    return tr


def _neighbour_counts(xy: np.ndarray, t: np.ndarray, radius: float, exclude_s: float,
                      valid: np.ndarray | None = None) -> np.ndarray:
    """For each point, the number of (valid) points within ``radius`` metres whose time
    differs by more than ``exclude_s`` seconds (an STR-tree query, pairs in C)."""
    n = len(xy)
    if valid is None:
        valid = np.ones(n, dtype=bool)
    pts = shapely.points(xy[:, 0], xy[:, 1])
    tree = shapely.STRtree(pts)
    counts = np.zeros(n, dtype=np.int64)
    # Chunks bound the memory of the pair list in dense fields.
    for lo in range(0, n, 20000):
        src, dst = tree.query(pts[lo : lo + 20000], predicate="dwithin", distance=radius)
        src = src + lo
        ok = valid[dst] & (np.abs(t[dst] - t[src]) > exclude_s)
        counts += np.bincount(src[ok], minlength=n)
    return counts


def _reversals(t: np.ndarray, heading_deg: np.ndarray, speed: np.ndarray, window_s: float) -> np.ndarray:
    """Heading reversals (turns > 150 deg within 60 s while moving) in +-window/2 around each point."""
    n = len(t)
    rev = np.zeros(n, dtype=np.int64)
    moving = speed > 1.0
    j = 0
    events = []
    for i in range(n):
        while t[i] - t[j] > 60.0:
            j += 1
        if moving[i] and moving[j]:
            d = abs((heading_deg[i] - heading_deg[j] + 180.0) % 360.0 - 180.0)
            if d > 150.0 and (not events or t[i] - events[-1] > 30.0):
                events.append(t[i])
    ev = np.asarray(events)
    if len(ev):
        rev = np.searchsorted(ev, t + window_s / 2) - np.searchsorted(ev, t - window_s / 2)
    return rev


def classify(track: Track, params: TrackParams = TrackParams()) -> np.ndarray:
    """In-field (1) / road (0) per point, two stages.

    Stage 1 (`classify_points`) marks points by local evidence; the fields inferred from
    them (`infer_fields`) then decide: a point is in a field when it lies inside (or within
    ``inside_margin_m`` of) an inferred field polygon and is not travelling at road speed.
    The polygon step removes road stretches that happen to be dense (passed several
    times) but never form a field-sized combed area, and recovers field points with
    little local evidence (first and last swaths, turns at the headland).
    """
    stage1 = classify_points(track, params)
    fields = infer_fields(track.xy, stage1, params)
    inside = np.zeros(len(stage1), dtype=bool)
    for f in fields:
        inside |= shapely.contains_xy(f.polygon.buffer(params.inside_margin_m), track.xy[:, 0], track.xy[:, 1])
    return (inside & (track.speed_kmh <= params.max_field_speed_kmh)).astype(np.int64)


def classify_points(track: Track, params: TrackParams = TrackParams()) -> np.ndarray:
    """Stage 1: in-field (1) / road (0) per point from local evidence only."""
    moving = track.speed_kmh >= params.min_moving_kmh
    # Only moving passes count: a harvester parked twice at one roadside spot is not a field.
    dens = _neighbour_counts(track.xy, track.t_s, params.radius_m, params.exclude_s, moving)
    rev = _reversals(track.t_s, track.heading_deg, track.speed_kmh, params.reversal_window_s)
    # Jumps between consecutive points: in a field the logger's points are a few metres
    # apart; long hops (transit at speed, or a logging gap) are not field work.
    hop = np.hypot(*np.diff(track.xy, axis=0).T)
    step = np.maximum(np.r_[0.0, hop], np.r_[hop, 0.0])
    raw = (((dens >= params.min_density) | (rev >= 2)) & (track.speed_kmh <= params.max_field_speed_kmh)
           & (step <= params.max_field_step_m)).astype(float)
    k = max(1, params.smooth_n)
    if k > 1 and len(raw) > k:
        # Stationary points carry no evidence: they take the majority of the moving points
        # around them in time.
        w = moving.astype(float)
        num = np.convolve(raw * w, np.ones(k), mode="same")
        den = np.convolve(w, np.ones(k), mode="same")
        raw = np.where(den > 0, num / np.maximum(den, 1e-9), raw) >= 0.5
    return raw.astype(np.int64)


@dataclass
class FieldInfo:
    polygon: object  # shapely Polygon, ENU metres
    n_points: int
    area_m2: float
    hull_area_m2: float


def infer_fields(xy: np.ndarray, in_field: np.ndarray, params: TrackParams = TrackParams()) -> list[FieldInfo]:
    """Cluster in-field points into fields; boundary = closed buffered track."""
    idx = np.nonzero(np.asarray(in_field).astype(bool))[0]
    pts = xy[idx]
    if len(pts) < params.min_field_points:
        return []
    # The track as runs of consecutive in-field points (a hop longer than 2 cluster widths
    # breaks a run), each buffered as one line: far fewer shapes to union than discs.
    hop = np.hypot(*np.diff(pts, axis=0).T)
    cuts = np.nonzero((np.diff(idx) != 1) | (hop > 2 * params.cluster_m))[0] + 1
    runs = [r for r in np.split(pts, cuts)]
    shapes = [shapely.LineString(r) if len(r) > 1 else shapely.Point(r[0]) for r in runs]
    union = shapely.union_all(shapely.buffer(np.array(shapes, dtype=object), params.cluster_m / 2, quad_segs=4))
    geoms = list(union.geoms) if isinstance(union, MultiPolygon) else [union]
    out = []
    tree_pts = shapely.points(pts)
    for g in geoms:
        # Closing fills the gaps between swaths; the final erosion leaves half a cut width
        # around the outermost track lines (the area the cutter actually covered).
        closed = g.buffer(params.cluster_m, quad_segs=4).buffer(
            -params.cluster_m - max(0.0, params.cluster_m / 2 - params.swath_m / 2), quad_segs=4)
        if closed.is_empty:
            continue
        n = int(shapely.contains_xy(g, pts[:, 0], pts[:, 1]).sum())
        if n < params.min_field_points or closed.area < params.min_field_area_m2:
            continue
        # A road driven several times is dense too, but it is a strip: area / perimeter is
        # half its width. A combed field is wide.
        if closed.area / max(closed.length, 1e-9) < params.min_field_half_width_m:
            continue
        hull = shapely.convex_hull(shapely.multipoints(pts[shapely.contains(g, tree_pts)]))
        out.append(FieldInfo(closed, n, float(closed.area), float(hull.area)))
    return out


def replay_filter(track: Track, params: TrackParams = TrackParams(), max_points: int | None = None) -> dict:
    """Run the EKF over a track with simulated outages; error stats in metres."""
    n = len(track.t_s) if max_points is None else min(len(track.t_s), max_points)
    f = PositionFilter(FusionParams(wheelbase_m=params.wheelbase_m, speed_sigma_frac=params.replay_speed_sigma_frac,
                                    steering_sigma_deg=params.replay_steering_sigma_deg,
                                    heading_noise_rad_per_sqrt_s=params.replay_heading_noise))
    errors, hold_errors, innov = [], [], []
    outage_start = None
    prev_h = None
    last_xy = None
    rejected = 0
    for i in range(n):
        t = float(track.t_s[i])
        if i and t - float(track.t_s[i - 1]) > 30.0:
            rejected += f.rejected
            f = PositionFilter(f.p)  # gap in the log (harvester off): restart
            prev_h = None
            outage_start = None
        v = float(track.speed_kmh[i]) / 3.6
        h = track_deg_to_heading_rad(float(track.heading_deg[i]))
        steer = 0.0
        if prev_h is not None and v > 0.3 and i:
            dt_ = max(1e-3, t - float(track.t_s[i - 1]))
            yaw_rate = ((h - prev_h + math.pi) % (2 * math.pi) - math.pi) / dt_
            steer = math.degrees(math.atan(params.wheelbase_m * yaw_rate / v))
            steer = max(-40.0, min(40.0, steer))
        prev_h = h
        f.predict(t)
        x, y = track.xy[i]
        phase = t % params.outage_every_s
        in_outage = params.outage_every_s - params.outage_s <= phase
        if in_outage and f.initialised and f.heading_known:
            if outage_start is None:
                outage_start = t
        else:
            if outage_start is not None:
                est = f.estimate()
                if est is not None and last_xy is not None:
                    errors.append(math.hypot(est.x_m - x, est.y_m - y))
                    # Reference: what a navigator without the filter knows (the last fix).
                    hold_errors.append(math.hypot(last_xy[0] - x, last_xy[1] - y))
                outage_start = None
            est = f.estimate()
            if est is not None:
                innov.append(math.hypot(est.x_m - x, est.y_m - y))
            f.update_gps(t, float(x), float(y), 1.5, track_rad=h if v > 0.5 else None)
            last_xy = (float(x), float(y))
        f.set_odometry(v, steer)
    nan = float("nan")
    return {"outages": len(errors), "outage_err_median_m": float(np.median(errors)) if errors else nan,
            "outage_err_p95_m": float(np.percentile(errors, 95)) if errors else nan,
            "hold_err_median_m": float(np.median(hold_errors)) if hold_errors else nan,
            "innovation_median_m": float(np.median(innov)) if innov else float("nan"),
            "rejected": rejected + f.rejected}


def scores(pred: np.ndarray, label: np.ndarray) -> dict:
    """Accuracy and F1 of both classes (labels -1 ignored)."""
    ok = label >= 0
    p, y = pred[ok], label[ok]
    out = {"n": int(ok.sum()), "accuracy": float(np.mean(p == y)) if len(y) else float("nan")}
    for cls, name in ((1, "f1_field"), (0, "f1_road")):
        tp = int(np.sum((p == cls) & (y == cls)))
        fp = int(np.sum((p == cls) & (y != cls)))
        fn = int(np.sum((p != cls) & (y == cls)))
        out[name] = 2 * tp / (2 * tp + fp + fn) if (2 * tp + fp + fn) else float("nan")
        out[f"tp{cls}"], out[f"fp{cls}"], out[f"fn{cls}"] = tp, fp, fn
    return out


def analyse_track(path: str | Path, params: TrackParams = TrackParams(), replay: bool = True,
                  replay_points: int | None = 3000) -> dict:
    """Everything for one track, as a JSON-friendly dict."""
    tr = load_track(path)
    pred = classify(tr, params)
    fields = infer_fields(tr.xy, pred, params)
    label_fields = infer_fields(tr.xy, (tr.label == 1).astype(int), params) if np.any(tr.label == 1) else []
    row = {"track": tr.name, "points": int(len(tr.t_s)), **scores(pred, tr.label),
           "fields": len(fields), "worked_area_ha": sum(f.area_m2 for f in fields) / 1e4,
           "label_fields": len(label_fields),
           "label_area_ha": sum(f.area_m2 for f in label_fields) / 1e4}
    if replay:
        row.update(replay_filter(tr, params, max_points=replay_points))
    return row


def analyse_dir(directory: str | Path, params: TrackParams = TrackParams(), replay: bool = True,
                limit: int | None = None, replay_points: int | None = 3000) -> list[dict]:
    paths = sorted(Path(directory).glob("*.csv"), key=lambda p: (len(p.stem), p.stem))
    if limit is not None:
        paths = paths[:limit]
    return [analyse_track(p, params, replay, replay_points) for p in paths]


def params_outage_text(rows: list[dict]) -> str:
    return f"{sum(r.get('outages', 0) for r in rows)} simulated GPS outages of 10 s;"


def format_table(rows: list[dict]) -> str:
    head = (f"{'track':26s} {'pts':>6s} {'acc':>6s} {'F1fld':>6s} {'F1road':>6s} {'fields':>6s} "
            f"{'ha':>7s} {'lblF':>5s} {'lbl_ha':>7s} {'out_med':>7s} {'out_p95':>7s} {'hold':>7s}")
    lines = [head]
    for r in rows:
        lines.append(f"{r['track']:26s} {r['points']:6d} {r['accuracy']:6.3f} {r['f1_field']:6.3f} "
                     f"{r['f1_road']:6.3f} {r['fields']:6d} {r['worked_area_ha']:7.2f} {r['label_fields']:5d} "
                     f"{r['label_area_ha']:7.2f} {r.get('outage_err_median_m', float('nan')):7.2f} "
                     f"{r.get('outage_err_p95_m', float('nan')):7.2f} {r.get('hold_err_median_m', float('nan')):7.2f}")
    if rows:
        tp1 = sum(r["tp1"] for r in rows)
        fp1 = sum(r["fp1"] for r in rows)
        fn1 = sum(r["fn1"] for r in rows)
        tp0 = sum(r["tp0"] for r in rows)
        fp0 = sum(r["fp0"] for r in rows)
        fn0 = sum(r["fn0"] for r in rows)
        n = sum(r["n"] for r in rows)
        acc = (tp1 + tp0) / n if n else float("nan")
        f1 = 2 * tp1 / (2 * tp1 + fp1 + fn1) if tp1 else 0.0
        f0 = 2 * tp0 / (2 * tp0 + fp0 + fn0) if tp0 else 0.0
        base = (tp1 + fn1) / n if n else float("nan")
        outs = [r["outage_err_median_m"] for r in rows if "outage_err_median_m" in r
                and math.isfinite(r["outage_err_median_m"])]
        holds = [r["hold_err_median_m"] for r in rows if "hold_err_median_m" in r
                 and math.isfinite(r["hold_err_median_m"])]
        lines.append(f"ALL {n} points: accuracy {acc:.3f} (all-field baseline {base:.3f}), F1 field {f1:.3f}, "
                     f"F1 road {f0:.3f}; fields {sum(r['fields'] for r in rows)} "
                     f"(labels: {sum(r['label_fields'] for r in rows)}), worked area "
                     f"{sum(r['worked_area_ha'] for r in rows):.1f} ha (labels: "
                     f"{sum(r['label_area_ha'] for r in rows):.1f} ha)"
                     + (f"; {params_outage_text(rows)} median of per-track median errors: filter "
                        f"{np.median(outs):.2f} m, last-fix hold {np.median(holds):.2f} m" if outs else ""))
    return "\n".join(lines)
