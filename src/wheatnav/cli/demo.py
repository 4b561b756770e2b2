"""``wheatnav demo [--out DIR]``: the main job -- simulated harvest of the default field."""

from __future__ import annotations

from wheatnav.cli.simulate import add_common, simulate_and_report


def cmd_demo(args) -> int:
    return simulate_and_report(args, None, "demo")


def register(sub) -> None:
    p = sub.add_parser("demo", help="simulate the harvest of the default field (the main job)",
                       description="Simulates the harvest of the default field with the default camera, "
                                   "vision profile and navigation config, and writes a report folder: "
                                   "index.html (coverage map, trajectory, steering and lateral error plots, "
                                   "vision figures at each end of field) and metrics.json.")
    p.add_argument("--out", default="out/demo", metavar="DIR", help="report folder (default: out/demo)")
    add_common(p)
    p.set_defaults(func=cmd_demo)
