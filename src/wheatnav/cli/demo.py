"""``wheatnav demo [--out DIR]``: the main job -- simulated harvest of the default field."""

from __future__ import annotations

import sys
from pathlib import Path

from wheatnav.cli.simulate import add_common, parse_sets, run_one, summary_line


def cmd_demo(args) -> int:
    from wheatnav.sim.scenario import load_scenario

    scn = load_scenario(None, parse_sets(args.set))
    out = Path(args.out)
    m = run_one(scn, out, args, "demo", "wheatnav " + " ".join(sys.argv[1:]))
    print(summary_line(m))
    print(f"report: {out / 'index.html'}")
    return 0 if m.get("final_state") == "done" else 1


def register(sub) -> None:
    p = sub.add_parser("demo", help="simulate the harvest of the default field (the main job)",
                       description="Simulates the harvest of the default field with the default camera, "
                                   "vision profile and navigation config, and writes a report folder: "
                                   "index.html (coverage map, trajectory, steering and lateral error plots, "
                                   "vision figures at each end of field) and metrics.json.")
    p.add_argument("--out", default="out/demo", metavar="DIR", help="report folder (default: out/demo)")
    add_common(p)
    p.set_defaults(func=cmd_demo)
