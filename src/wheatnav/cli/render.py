"""``wheatnav render``: write a labelled dataset of rendered field frames."""

from __future__ import annotations

import sys


def register(sub) -> None:
    p = sub.add_parser("render", help="render a labelled dataset of field frames (image, mask, labels)")
    p.add_argument("--scenario", metavar="FILE", help="scenario TOML (default: packaged defaults)")
    p.add_argument("--out", metavar="DIR", help="output folder")
    p.add_argument("--count", type=int, default=12, metavar="N", help="number of frames (default 12)")
    p.add_argument("--seed", type=int, metavar="S", help="override the scenario seed")
    p.add_argument("--time", metavar="HH:MM", help="override sun.time (local clock)")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="dotted scenario override, TOML value syntax (repeatable), e.g. soil.similarity=0.9")
    p.add_argument("--preset", action="append", default=[], metavar="NAME",
                   help="condition preset (repeatable); see --list-presets")
    p.add_argument("--list-presets", action="store_true", help="print the condition presets and exit")
    p.add_argument("--format", default="jpg", choices=("jpg", "png"), help="frame image format")
    p.add_argument("--quiet", action="store_true", help="no per-frame lines")
    p.set_defaults(func=run)


def run(args) -> int:
    from wheatnav.sim.dataset import PRESETS, preset_overrides, write_dataset
    from wheatnav.sim.scenario import load_scenario, parse_override

    if args.list_presets:
        for name, ov in PRESETS.items():
            print(f"{name:14s} " + " ".join(f"{k}={v!r}" for k, v in ov.items()))
        return 0
    if not args.out:
        raise ValueError("--out DIR is required")
    if args.count < 1 or args.count > 100_000:
        raise ValueError(f"--count {args.count}: must be 1-100000")
    # validate everything before anything is written
    overrides = preset_overrides(args.preset)
    for item in args.set:
        k, v = parse_override(item)
        overrides[k] = v
    if args.time is not None:
        overrides["sun.time"] = args.time
    if args.seed is not None:
        overrides["seed"] = args.seed
    scn = load_scenario(args.scenario, overrides)
    n = write_dataset(scn, args.out, args.count, args.format,
                      log=None if args.quiet else (lambda s: print(s, file=sys.stderr)))
    print(f"wrote {n} frames to {args.out}")
    return 0
