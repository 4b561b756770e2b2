"""Compare our fixes with gpsd's own decoding of the same logs (gpsd regression ``.chk``).

A ``.chk`` file holds, in order, the NMEA gpsd passed through (or, for binary
receivers, synthesised) and the JSON reports it emitted. gpsd emits several TPV
reports per receiver cycle as sentences arrive; the last TPV with a given time is the
cycle's final state, which is what our epoch assembler emits once per epoch.

Rules (documented in docs/gps.md):

* **Binary-protocol files are excluded**: a log is binary when less than half of its
  non-comment bytes are well-framed NMEA lines (UBX, SiRF, GREIS, ... dumps).
* **gpsd fixes in scope**: TPV reports with ``mode`` >= 2, a ``time``, ``lat`` and ``lon``;
  per time, the last such report. Reports whose preceding echoed sentence is not a line
  of the log (gpsd-synthesised NMEA from a binary message) are out of scope.
* **Match**: we emitted a fix with the same time (to the millisecond), the same mode and
  a position within ``tol_deg`` (1e-6 degrees) in latitude and longitude. Times are
  compared modulo the 1024-week GPS rollover: gpsd moves old receiver dates forward by
  1024 weeks with a heuristic that depends on its build date (rst39, neo-m8n); we
  report what the receiver said.
"""

from __future__ import annotations

import datetime as dt
import json
from dataclasses import dataclass, field
from pathlib import Path

from wheatnav.gps.fix import Fix, iso_time
from wheatnav.gps.reader import ReaderStats, read_nmea_bytes


@dataclass
class FileResult:
    """Per-log comparison."""

    name: str
    binary: bool
    nmea_fraction: float
    gpsd_fixes: int = 0
    matched: int = 0
    our_fixes: int = 0
    mismatches: list = field(default_factory=list)
    stats: ReaderStats | None = None

    @property
    def rate(self) -> float | None:
        return self.matched / self.gpsd_fixes if self.gpsd_fixes else None


def nmea_fraction(data: bytes) -> float:
    """Share of non-comment bytes that sit in lines that look like NMEA sentences."""
    total = nmea_bytes = 0
    for line in data.splitlines():
        if line.startswith(b"#"):
            continue
        total += len(line) + 1
        s = line.strip()
        if s[:1] in (b"$", b"!") and b"*" in s[-4:] and all(32 <= b < 127 for b in s):
            nmea_bytes += len(line) + 1
    return nmea_bytes / total if total else 0.0


def gpsd_fixes(chk: bytes, log_lines: set[bytes]) -> dict[str, dict]:
    """In-scope gpsd fixes of a ``.chk`` file: ISO time -> last TPV with that time."""
    out: dict[str, dict] = {}
    in_scope = False
    for line in chk.splitlines():
        line = line.strip()
        if line.startswith(b"{"):
            try:
                report = json.loads(line)
            except ValueError:
                continue
            if report.get("class") != "TPV" or not in_scope:
                continue
            if report.get("mode", 0) >= 2 and "time" in report and "lat" in report and "lon" in report:
                out[report["time"]] = report
        elif line[:1] in (b"$", b"!"):
            in_scope = line in log_lines
    return out


def compare_file(log: Path, chk: Path | None = None, tol_deg: float = 1e-6) -> FileResult:
    """Run our reader over ``log`` and compare with gpsd's ``log.chk``."""
    data = log.read_bytes()
    chk = chk or log.with_name(log.name + ".chk")
    frac = nmea_fraction(data)
    result = FileResult(log.name, frac < 0.5, frac)
    states, stats = read_nmea_bytes(data)
    result.stats = stats
    ours: dict[str, Fix] = {}
    for s in states:
        if isinstance(s, Fix) and s.time is not None:
            ours[iso_time(s.time)] = s
    result.our_fixes = len(ours)
    if result.binary or not chk.exists():
        return result
    log_lines = {ln.strip() for ln in data.splitlines()}
    theirs = gpsd_fixes(chk.read_bytes(), log_lines)
    result.gpsd_fixes = len(theirs)
    for t, rep in theirs.items():
        fix = ours.get(_normalise_time(t))
        if fix is None:
            fix = _rollover_match(ours, t)
        ok = (
            fix is not None
            and fix.mode == rep["mode"]
            and abs(fix.lat_deg - rep["lat"]) <= tol_deg
            and abs(fix.lon_deg - rep["lon"]) <= tol_deg
        )
        if ok:
            result.matched += 1
        elif len(result.mismatches) < 10:
            mine = None if fix is None else (fix.mode, fix.lat_deg, fix.lon_deg)
            result.mismatches.append((t, (rep["mode"], rep["lat"], rep["lon"]), mine))
    return result


_ROLLOVER = dt.timedelta(weeks=1024)


def _rollover_match(ours: dict[str, Fix], t: str) -> Fix | None:
    try:
        when = dt.datetime.fromisoformat(t.replace("Z", "+00:00"))
    except ValueError:
        return None
    for k in (-2, -1, 1, 2):
        fix = ours.get(iso_time(when + k * _ROLLOVER) or "")
        if fix is not None:
            return fix
    return None


def _normalise_time(t: str) -> str:
    try:
        when = dt.datetime.fromisoformat(t.replace("Z", "+00:00"))
    except ValueError:
        return t
    return iso_time(when) or t


def check_dir(directory: Path) -> list[FileResult]:
    """Compare every ``*.log`` with a ``.chk`` beside it, sorted by name."""
    return [compare_file(p) for p in sorted(Path(directory).glob("*.log"))]


def format_table(results: list[FileResult]) -> str:
    """Per-file and overall match table (plain text)."""
    rows = [f"{'file':40s} {'gpsd':>6s} {'match':>6s} {'rate':>7s} {'ours':>6s} {'rejected':>8s}"]
    tot_g = tot_m = 0
    excluded = []
    for r in results:
        if r.binary:
            excluded.append(f"{r.name} (NMEA bytes {100 * r.nmea_fraction:.0f}%)")
            continue
        rej = r.stats.rejected_total if r.stats else 0
        rate = "-" if r.rate is None else f"{100 * r.rate:6.2f}%"
        rows.append(f"{r.name:40s} {r.gpsd_fixes:6d} {r.matched:6d} {rate:>7s} {r.our_fixes:6d} {rej:8d}")
        tot_g += r.gpsd_fixes
        tot_m += r.matched
    overall = 100.0 * tot_m / tot_g if tot_g else 0.0
    rows.append(f"{'OVERALL':40s} {tot_g:6d} {tot_m:6d} {overall:6.2f}%")
    rows.append("excluded as binary-protocol (< 50% of bytes in NMEA lines): " + (", ".join(excluded) or "none"))
    return "\n".join(rows)
