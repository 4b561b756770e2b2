"""``wheatnav imu``: summarise Android GnssLogger sensor logs (the phone gyroscope's yaw rate).

    wheatnav imu LOG.txt [LOG2.txt ...] [--json]

Per file: records per type with their rate, the yaw rate about the vertical (mean, std,
net turn), the phone's mount (which device axis points up) and the bad lines skipped. A file
that cannot be read or holds no sensor record gives one line naming it; the others are still
summarised and the exit status is 1 at the end. See docs/imu.md.
"""

from __future__ import annotations

import json
import sys


def cmd_imu(args) -> int:
    from wheatnav.cli.main import _one_line
    from wheatnav.imu.summary import format_summary, summarise_log

    bad = 0
    for path in args.files:
        try:
            s = summarise_log(path)
        except (OSError, ValueError) as exc:
            bad += 1
            msg = _one_line(exc)
            if not msg.startswith(str(path)):
                msg = f"{path}: {msg}"
            print(f"wheatnav imu: error: {msg}", file=sys.stderr)
            continue
        print(json.dumps(s) if args.json else format_summary(s), flush=True)
    if bad:
        print(f"wheatnav imu: {bad} of {len(args.files)} files failed", file=sys.stderr)
    return 1 if bad else 0


def register(sub) -> None:
    p = sub.add_parser("imu", help="summarise phone sensor logs (GnssLogger Gyro/Accel lines)",
                       description=__doc__.split("\n\n", 1)[1] if __doc__ else None)
    p.add_argument("files", nargs="+", metavar="FILE", help="GnssLogger log files")
    p.add_argument("--json", action="store_true", help="one JSON object per file per line")
    p.set_defaults(func=cmd_imu)
