"""Our NMEA decoding against gpsd's own (regression .chk files), and decoding speed.

    .venv/bin/python benchmarks/gps_vs_gpsd.py [DIR]

DIR defaults to ../shared/data/nmea/gpsd/daemon. Prints the per-file match table (gpsd
fixes in scope, matched, rate, our fixes, rejected sentences), the overall rate, the
files excluded as binary-protocol, and our decoding throughput as a ratio against a
reference measured in the same run (bare line split + checksum, no decoding).
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

from wheatnav.gps.gpsdcheck import check_dir, format_table
from wheatnav.gps.reader import read_nmea_bytes


def _reference(data: bytes) -> int:
    """Minimal work any NMEA reader does: split lines, XOR checksum."""
    n = 0
    for line in data.splitlines():
        if line[:1] == b"$" and b"*" in line:
            body, _, ck = line[1:].rpartition(b"*")
            x = 0
            for b in body:
                x ^= b
            n += ck[:2] == b"%02X" % x
    return n


def main(argv: list[str]) -> int:
    root = Path(__file__).resolve().parents[1]
    directory = Path(argv[0]) if argv else root.parent / "shared" / "data" / "nmea" / "gpsd" / "daemon"
    if not directory.is_dir():
        print(f"gps_vs_gpsd: error: {directory}: not a directory", file=sys.stderr)
        return 2
    results = check_dir(directory)
    print(format_table(results))
    blob = b"".join(p.read_bytes() for p in sorted(directory.glob("*.log")))
    t0 = time.perf_counter()
    _reference(blob)
    t_ref = time.perf_counter() - t0
    t0 = time.perf_counter()
    _, stats = read_nmea_bytes(blob)
    t_ours = time.perf_counter() - t0
    print(f"speed: {stats.sentences} sentences, {len(blob) / 1e6:.1f} MB; ours {t_ours:.3f} s "
          f"({stats.sentences / t_ours:,.0f} sentences/s), reference split+checksum {t_ref:.3f} s; "
          f"ratio ours/reference {t_ours / t_ref:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
