"""``wheatnav gps``: read fixes from any GPS source; check our NMEA decoding against gpsd."""

from __future__ import annotations

import json
import sys
from pathlib import Path


def register(subparsers) -> None:
    parser = subparsers.add_parser("gps", help="read GPS fixes (NMEA, gpsd, serial, TCP, UDP)")
    sub = parser.add_subparsers(dest="gps_command", metavar="SUBCOMMAND")

    read = sub.add_parser("read", help="print the fixes from a source")
    read.add_argument("source", help="log file, -, /dev/ttyUSB0, tcp://HOST:PORT, tcp://:PORT, "
                                     "udp://:PORT, gpsd://HOST:PORT")
    read.add_argument("--json", action="store_true", help="one JSON object per fix per line")
    read.add_argument("--all", action="store_true", help="also print no-fix epochs (mode 1)")
    read.add_argument("--max-fixes", type=int, default=None, metavar="N", help="stop after N fixes")
    read.add_argument("--timeout", type=float, default=None, metavar="S",
                      help="stop after S seconds without data (live sources)")
    read.add_argument("--baud", type=int, default=4800, help="serial baud rate (default 4800)")
    read.add_argument("--require-checksum", action="store_true",
                      help="reject NMEA sentences without a *hh checksum")
    read.set_defaults(func=_read)

    check = sub.add_parser("check-gpsd", help="compare our fixes with gpsd's .chk reports")
    check.add_argument("directory", type=Path, help="folder of gpsd regression logs (*.log + *.log.chk)")
    check.add_argument("--json", action="store_true", help="per-file results as JSON lines")
    check.set_defaults(func=_check)
    parser.set_defaults(func=lambda args: (parser.print_help(), 2)[1])


def _read(args) -> int:
    from wheatnav.gps.fix import Fix, iso_time
    from wheatnav.gps.sources import open_source

    if args.max_fixes is not None and args.max_fixes < 1:
        raise ValueError(f"--max-fixes {args.max_fixes} must be >= 1")
    source = open_source(args.source, baud=args.baud, require_checksum=args.require_checksum)
    if getattr(source, "port", None) is not None and args.source.split("://", 1)[0] in ("tcp", "udp"):
        print(f"wheatnav gps: listening on port {source.port} ({args.source})", file=sys.stderr)
    fixes = no_fix = 0
    try:
        for state in source.states(timeout_s=args.timeout):
            if isinstance(state, Fix):
                fixes += 1
            else:
                no_fix += 1
                if not args.all:
                    continue
            if args.json:
                print(json.dumps(state.to_json_dict()), flush=True)
            elif isinstance(state, Fix):
                alt = "" if state.alt_m is None else f" alt {state.alt_m:.1f} m"
                print(f"{iso_time(state.time) or '(no date)'} {state.lat_deg:.7f} {state.lon_deg:.7f}"
                      f"{alt} mode {state.mode} q {state.quality} sats {state.satellites} "
                      f"hdop {state.hdop}", flush=True)
            else:
                print(f"{iso_time(state.time) or '-'} no fix: {state.reason.value}", flush=True)
            if args.max_fixes is not None and fixes >= args.max_fixes:
                break
    finally:
        source.close()
    stats = source.stats
    print(f"wheatnav gps: {source.name}: {fixes} fixes, {no_fix} no-fix epochs; {stats.summary()}",
          file=sys.stderr)
    for reason, message, raw in stats.samples[:5]:
        print(f"  rejected ({reason}): {message}: {raw[:60]!r}", file=sys.stderr)
    return 0


def _check(args) -> int:
    from wheatnav.gps.gpsdcheck import check_dir, format_table

    if not args.directory.is_dir():
        raise ValueError(f"{args.directory}: not a directory")
    results = check_dir(args.directory)
    if not results:
        raise ValueError(f"{args.directory}: no *.log files")
    if args.json:
        for r in results:
            print(json.dumps({"file": r.name, "binary": r.binary, "gpsd_fixes": r.gpsd_fixes,
                              "matched": r.matched, "our_fixes": r.our_fixes,
                              "rejected": dict(r.stats.rejected) if r.stats else {}}))
    else:
        print(format_table(results))
    return 0

