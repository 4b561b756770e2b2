"""``wheatnav field``: record a field boundary, show it, analyse harvester tracks."""

from __future__ import annotations

import json
import math
import sys
import threading
import time
from pathlib import Path


def register(subparsers) -> None:
    parser = subparsers.add_parser("field", help="field boundary: record, show, geofence; harvester tracks")
    sub = parser.add_subparsers(dest="field_command", metavar="SUBCOMMAND")

    rec = sub.add_parser("record", help="record a boundary from a GPS source")
    rec.add_argument("--gps", required=True, metavar="SOURCE", help="GPS source (see wheatnav gps read)")
    rec.add_argument("--out", required=True, type=Path, help="output GeoJSON file")
    how = rec.add_mutually_exclusive_group()
    how.add_argument("--corners-from-stops", action="store_true",
                     help="non-interactive: each stop of >= --stop-s seconds is a corner")
    how.add_argument("--edge", action="store_true",
                     help="non-interactive: drive along the edge, keep a point every --mark-every metres")
    rec.add_argument("--mark-every", type=float, default=None, metavar="M",
                     help="record along the edge, a point every M metres (implies --edge; default 2 m)")
    rec.add_argument("--average", type=float, default=5.0, metavar="S", help="corner averaging window, s")
    rec.add_argument("--stop-s", type=float, default=8.0, help="minimum stop at a corner, s")
    rec.add_argument("--stop-radius", type=float, default=1.5, help="stop radius, m")
    rec.add_argument("--shape", choices=("rectangle", "polygon"), default="rectangle")
    rec.add_argument("--timeout", type=float, default=None, metavar="S",
                     help="stop after S seconds without GPS data")
    rec.set_defaults(func=_record)

    show = sub.add_parser("show", help="summarise and draw a boundary GeoJSON")
    show.add_argument("boundary", type=Path)
    show.add_argument("--png", type=Path, default=None, help="also draw it to this PNG")
    show.set_defaults(func=_show)

    fence = sub.add_parser("fence", help="check positions (lat,lon per line on stdin or --at) against a boundary")
    fence.add_argument("boundary", type=Path)
    fence.add_argument("--at", action="append", default=[], metavar="LAT,LON")
    fence.add_argument("--margin", type=float, default=1.0, help="near-edge margin, m")
    fence.set_defaults(func=_fence)

    tracks = sub.add_parser("tracks", help="harvester tracks: in-field/road split vs labels, fields, area")
    tracks.add_argument("directory", type=Path)
    tracks.add_argument("--json", action="store_true", help="one JSON object per track")
    tracks.add_argument("--limit", type=int, default=None, help="only the first N tracks")
    tracks.add_argument("--no-replay", action="store_true", help="skip the position-filter replay")
    tracks.add_argument("--replay-points", type=int, default=3000,
                        help="replay at most this many points per track (0 = all)")
    tracks.set_defaults(func=_tracks)
    parser.set_defaults(func=lambda args: (parser.print_help(), 2)[1])


def _record(args) -> int:
    from wheatnav.field.record import BoundaryRecorder
    from wheatnav.gps.fix import Fix
    from wheatnav.gps.sources import open_source

    if args.mark_every is not None and not args.corners_from_stops:
        args.edge = True
    if args.mark_every is not None and not args.mark_every > 0:
        raise ValueError(f"--mark-every {args.mark_every} must be > 0 metres")
    # a NaN window compared False everywhere: "no GPS fix received" on a log full of fixes
    for flag, v in (("--average", args.average), ("--stop-s", args.stop_s), ("--stop-radius", args.stop_radius)):
        if not (math.isfinite(v) and v > 0):
            raise ValueError(f"{flag} {v:g} must be a finite number > 0")
    if args.timeout is not None and not (math.isfinite(args.timeout) and args.timeout > 0):
        raise ValueError(f"--timeout {args.timeout:g} must be a finite number of seconds > 0")
    interactive = not (args.corners_from_stops or args.edge)
    if interactive and args.gps == "-":
        raise ValueError("--gps -: standard input cannot carry both NMEA and Enter presses; "
                         "use --corners-from-stops or --edge")
    rec = BoundaryRecorder(average_s=args.average, stop_s=args.stop_s, stop_radius_m=args.stop_radius,
                           every_m=args.mark_every or 2.0)
    source = open_source(args.gps)
    lock = threading.Lock()
    done = threading.Event()
    fixes = [0]

    errors: list[BaseException] = []

    def pump():
        try:
            for state in source.states(timeout_s=args.timeout):
                if done.is_set():
                    break
                if isinstance(state, Fix):
                    # Interactive marks use the wall clock of the key press; recorded logs
                    # replay instantly, so stops are measured in receiver time.
                    t = time.monotonic() if interactive or state.time is None else state.time.timestamp()
                    with lock:
                        rec.add_fix(state, t)
                        fixes[0] += 1
        except (OSError, ValueError) as exc:
            if not done.is_set():  # closing the source to stop is not an error
                errors.append(exc)
        finally:
            done.set()

    th = threading.Thread(target=pump, daemon=True)
    th.start()
    if interactive:
        print("Walk to a corner, wait a few seconds, press Enter to mark it; 'q' + Enter (or EOF) to finish.",
              file=sys.stderr)
        for line in sys.stdin:
            if line.strip().lower() in ("q", "quit", "done"):
                break
            with lock:
                c = rec.mark_corner(time.monotonic())
            if c is None:
                print("  no fix yet: averaging the next fixes for this corner", file=sys.stderr)
            else:
                print(f"  corner {len(rec.corners)}: E {c.x_m:.2f} N {c.y_m:.2f} m "
                      f"({c.n_fixes} fixes, spread {c.spread_m:.2f} m)", file=sys.stderr)
        done.set()
        source.close()  # unblocks a pump waiting on a quiet link
        th.join(timeout=5.0)
    else:
        th.join()
        source.close()
    if errors:
        raise errors[0]
    with lock:
        if args.corners_from_stops:
            rec.corners_from_stops()
        boundary = rec.boundary("edge" if args.edge else "corners", args.shape)
    boundary.save(args.out)
    print(f"wheatnav field: {args.out}: {len(rec.corners) if not args.edge else len(rec.edge_points)} "
          f"points from {fixes[0]} fixes, area {boundary.area_m2:.1f} m2", file=sys.stderr)
    return 0


def _show(args) -> int:
    from wheatnav.field.boundary import load_boundary
    from wheatnav.field.show import render_png, summary

    boundary = load_boundary(args.boundary)
    print(f"{args.boundary}:")
    print(summary(boundary))
    if args.png is not None:
        import cv2

        from wheatnav.atomic import write_bytes_atomic

        ok, buf = cv2.imencode(".png", render_png(boundary))
        if not ok:
            raise OSError(f"{args.png}: PNG encoding failed")
        write_bytes_atomic(args.png, buf.tobytes())
        print(f"drawn to {args.png}")
    return 0


def _fence(args) -> int:
    from wheatnav.field.boundary import load_boundary
    from wheatnav.field.enu import geodetic_to_enu
    from wheatnav.field.geofence import Geofence

    boundary = load_boundary(args.boundary)
    fence = Geofence(boundary, args.margin)
    items = args.at or [ln.strip() for ln in sys.stdin if ln.strip()]
    bad = 0
    for item in items:
        try:
            lat, lon = (float(v) for v in item.split(","))
            if not (math.isfinite(lat) and math.isfinite(lon)):
                raise ValueError(item)  # "nan" parses as a float but is no position
            e, n, _ = geodetic_to_enu(lat, lon, None, boundary.origin)
        except ValueError:
            print(f"wheatnav field fence: error: {item!r} is not LAT,LON in degrees", file=sys.stderr)
            bad += 1
            continue
        rep = fence.check(e, n)
        dist = "-" if rep.distance_m is None else f"{rep.distance_m:+.2f} m"
        print(f"{lat:.7f},{lon:.7f} {rep.state.value} {dist}")
    return 2 if bad else 0


def _tracks(args) -> int:
    from wheatnav.field.tracks import analyse_track, format_table

    if not args.directory.is_dir():
        raise ValueError(f"{args.directory}: not a directory")
    paths = sorted(args.directory.glob("*.csv"), key=lambda p: (len(p.stem), p.stem))
    if args.limit is not None and args.limit < 1:
        raise ValueError(f"--limit {args.limit} must be >= 1")  # [: -1] silently dropped the last track
    if args.limit:
        paths = paths[: args.limit]
    if not paths:
        raise ValueError(f"{args.directory}: no *.csv tracks")
    rows, failed = [], 0
    for p in paths:
        try:
            row = analyse_track(p, replay=not args.no_replay, replay_points=args.replay_points or None)
        except (ValueError, OSError) as exc:
            print(f"wheatnav field tracks: error: {exc}", file=sys.stderr)
            failed += 1
            continue
        rows.append(row)
        if args.json:
            print(json.dumps(row), flush=True)
    if not args.json:
        print(format_table(rows))
    return 2 if failed else 0
