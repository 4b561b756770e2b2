"""One log's summary for ``wheatnav imu``: records per type, rates, the yaw rate's statistics."""

from __future__ import annotations

import math
from pathlib import Path

from wheatnav.imu.gnsslogger import SensorLogReader
from wheatnav.imu.yaw import YawParams, YawRateEstimator, tilt_deg

CHUNK = 1 << 20
MAX_GAP_S = 0.5
"""Intervals between gyro samples longer than this are gaps: not integrated into ``turn_deg``."""


class _Span:
    __slots__ = ("n", "t_min", "t_max")

    def __init__(self) -> None:
        self.n = 0
        self.t_min = math.inf
        self.t_max = -math.inf

    def add(self, t: float) -> None:
        self.n += 1
        self.t_min = min(self.t_min, t)
        self.t_max = max(self.t_max, t)

    def rate_hz(self) -> float | None:
        span = self.t_max - self.t_min
        return (self.n - 1) / span if self.n > 1 and span > 0 else None


def summarise_log(path: str | Path, params: YawParams | None = None) -> dict:
    """Read a GnssLogger log and summarise its sensor content.

    Returns
    -------
    dict
        ``file``; ``records``: {type: {"count", "rate_hz"}} (rate from ``elapsedRealtimeNanos``,
        (count - 1) / time span, None for fewer than 2 samples); ``yaw_rate``: {"samples",
        "mean_dps", "std_dps" (population), "min_dps", "max_dps", "duration_s", "turn_deg"
        (trapezoidal integral, gaps over `MAX_GAP_S` left out), "gaps"} or None without gyro samples; ``up_device`` (the last gravity
        estimate, device frame, m/s^2) and ``tilt_deg`` (device axes from the vertical);
        ``bad_lines`` and ``rejected`` (by reason); ``other_lines`` (other record types).

    Raises
    ------
    OSError
        The file cannot be read.
    ValueError
        The file holds no sensor record.
    """
    path = Path(path)
    reader = SensorLogReader()
    est = YawRateEstimator(params)
    spans: dict[str, _Span] = {}
    n = 0
    mean = m2 = 0.0
    lo, hi = math.inf, -math.inf
    turn = 0.0
    gaps = 0
    first_t = last_t = last_r = None

    def take(records) -> None:
        nonlocal n, mean, m2, lo, hi, turn, gaps, first_t, last_t, last_r
        for r in records:
            spans.setdefault(r.kind, _Span()).add(r.t_s)
            s = est.update(r)
            if s is None:
                continue
            v = s.yaw_rate_dps
            n += 1
            d = v - mean
            mean += d / n
            m2 += d * (v - mean)
            lo, hi = min(lo, v), max(hi, v)
            if last_t is not None and s.t_s > last_t:
                if s.t_s - last_t > MAX_GAP_S:
                    gaps += 1
                else:
                    turn += 0.5 * (v + last_r) * (s.t_s - last_t)
            if first_t is None:
                first_t = s.t_s
            if last_t is None or s.t_s > last_t:
                last_t, last_r = s.t_s, v

    if path.is_dir():
        raise IsADirectoryError(f"{path}: is a directory, not a sensor log")
    with open(path, "rb") as fh:
        while data := fh.read(CHUNK):
            take(reader.feed(data))
        take(reader.finish())
    stats = reader.stats
    if not stats.records:
        what = f"{stats.rejected_total} bad lines" if stats.rejected_total else "none"
        raise ValueError(f"{path}: no GnssLogger sensor records (Gyro, Accel, ...; bad lines: {what})")
    up = est.gravity.up
    return {
        "file": str(path),
        "records": {k: {"count": sp.n, "rate_hz": sp.rate_hz()} for k, sp in sorted(spans.items())},
        "yaw_rate": None if n == 0 else {
            "samples": n, "mean_dps": mean, "std_dps": math.sqrt(m2 / n), "min_dps": lo, "max_dps": hi,
            "duration_s": last_t - first_t, "turn_deg": turn, "gaps": gaps,
        },
        "up_device": None if up is None else list(up),
        "tilt_deg": None if up is None else tilt_deg(up),
        "bad_lines": stats.rejected_total,
        "rejected": dict(stats.rejected),
        "rejected_samples": [{"reason": r, "message": m, "raw": raw.decode("latin-1")}
                             for r, m, raw in stats.samples[:3]],
        "other_lines": dict(stats.other),
        "gyro_before_gravity": est.stats.gyro_before_gravity,
        "duplicates_ignored": dict(est.stats.duplicates),
    }


def format_summary(s: dict) -> str:
    """The summary as one human line."""
    recs = ", ".join(
        f"{k} {v['count']}" + (f" ({v['rate_hz']:.4g} Hz)" if v["rate_hz"] else "")
        for k, v in s["records"].items())
    y = s["yaw_rate"]
    if y is None:
        yaw = "no yaw rate (needs Gyro or UncalGyro and Accel or UncalAccel records)"
    else:
        yaw = (f"yaw rate mean {y['mean_dps']:+.3f} std {y['std_dps']:.3f} deg/s over {y['samples']} samples "
               f"({y['duration_s']:.3f} s, turn {y['turn_deg']:+.2f} deg"
               + (f", {y['gaps']} gaps > {MAX_GAP_S:g} s not integrated" if y["gaps"] else "") + ")")
    mount = ""
    if s["tilt_deg"] is not None:
        ax, ang = min(((a, t) for a, t in s["tilt_deg"].items()), key=lambda p: min(p[1], 180 - p[1]))
        sign = "+" if ang <= 90 else "-"
        mount = f"; mount: {sign}{ax} up, {min(ang, 180 - ang):.1f} deg off vertical"
    return f"{s['file']}: {recs}; {yaw}{mount}; {s['bad_lines']} bad lines skipped"
