"""``wheatnav simulate --scenario FILE --out DIR``: closed-loop harvest of any scenario, with a report."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from wheatnav.nav.config import load_nav_config


class ProgressBar:
    """A one-line progress bar on stderr (plain lines when stderr is not a terminal)."""

    def __init__(self, label: str, stream=None, width: int = 30) -> None:
        self.label = label
        self.stream = stream or sys.stderr
        self.width = width
        self.t0 = time.perf_counter()
        self.tty = getattr(self.stream, "isatty", lambda: False)()
        self._last_pct = -10

    def __call__(self, fraction: float, text: str = "") -> None:
        pct = int(round(100 * max(0.0, min(1.0, fraction))))
        el = time.perf_counter() - self.t0
        if self.tty:
            n = int(self.width * pct / 100)
            self.stream.write(f"\r{self.label} [{'#' * n}{'.' * (self.width - n)}] {pct:3d}% {text} {el:5.0f}s ")
            if pct >= 100:
                self.stream.write("\n")
            self.stream.flush()
        elif pct >= self._last_pct + 10 or pct >= 100 > self._last_pct:
            self._last_pct = pct
            self.stream.write(f"{self.label}: {pct:3d}% {text} ({el:.0f} s)\n")
            self.stream.flush()


def add_common(p: argparse.ArgumentParser) -> None:
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override a scenario key (dotted, e.g. sun.time=12:00); repeatable")
    p.add_argument("--nav-config", metavar="FILE", help="navigation config TOML (default: packaged)")
    p.add_argument("--controller", choices=("edge", "centroid"), help="steering controller (default: config)")
    p.add_argument("--observer", choices=("vision", "truth"), default="vision",
                   help="vision = rendered frames through the vision pipeline (default); truth = world geometry")
    p.add_argument("--profile", metavar="NAME|FILE", help="vision profile (default: the packaged default)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")


def run_one(scenario, out: Path, args, label: str, command: str) -> dict:
    """Simulate ``scenario``, write the report into ``out``; returns the metrics."""
    from wheatnav.report import write_report
    from wheatnav.sim.harness import simulate

    nav_cfg = None
    if args.nav_config or args.controller:
        nav_cfg = load_nav_config(args.nav_config)
        if args.controller:
            nav_cfg = nav_cfg.with_values({"steering.controller": args.controller})
    profile = None
    if args.profile:
        from wheatnav.vision import load_profile

        profile = load_profile(args.profile)
    bar = None if args.quiet else ProgressBar(label)
    res = simulate(scenario, nav_config=nav_cfg, observer=args.observer, profile=profile, progress=bar)
    write_report(out, res, title=f"wheatnav {label}", command=command)
    return res.metrics


def summary_line(m: dict) -> str:
    def f(k, fmt):
        v = m.get(k)
        return "n/a" if v is None else format(v, fmt)

    eof = m.get("end_of_field_errors_m") or []
    worst = max((abs(e) for e in eof), default=float("nan"))
    return (f"harvested {f('harvested_fraction', '.2%')}, cut twice {f('double_cut_fraction', '.1%')}, "
            f"lateral RMS {f('lateral_error_rms_cm', '.1f')} cm (max {f('lateral_error_max_cm', '.1f')}), "
            f"end of field {len(eof)} events worst {worst:.2f} m, false {m.get('false_end_of_field')}, "
            f"boundary violations {m.get('boundary_violations')}, {m.get('final_state')}, "
            f"sim {f('sim_time_s', '.0f')} s in {f('wall_time_s', '.0f')} s")


def parse_sets(items: list[str]) -> dict:
    from wheatnav.sim.scenario import parse_override

    return dict(parse_override(s) for s in items)


def warn_edge_view(scn, nav_config_path: str | None, command: str) -> None:
    """One warning line on stderr when the scenario's bar and camera put the cut edge where vision
    reads the stand's top (`wheatnav.nav.control.edge_view_problem`); the run goes on."""
    from wheatnav.nav.control import edge_view_problem
    from wheatnav.sim.harness import _section_get, vehicle_params_from_scenario

    path = nav_config_path or _section_get(scn.nav, "config", "") or None
    problem = edge_view_problem(vehicle_params_from_scenario(scn), scn.camera_model().left_m,
                                load_nav_config(path).drive.overlap_m)
    if problem is not None:
        print(f"wheatnav {command}: warning: {problem}", file=sys.stderr, flush=True)


def simulate_and_report(args, scenario_path: str | None, label: str) -> int:
    """Run one scenario (``None``: the packaged default) closed loop, write its report, print a summary.

    Returns 0 when the field was finished (state DONE), 1 otherwise.
    """
    from wheatnav.sim.scenario import load_scenario

    scn = load_scenario(scenario_path, parse_sets(args.set))
    warn_edge_view(scn, args.nav_config, label.split()[0])
    out = Path(args.out)
    # before minutes of simulation: a report folder that cannot be made failed only at the end
    if out.exists() and not out.is_dir():
        raise ValueError(f"--out {out}: exists and is not a folder")
    out.mkdir(parents=True, exist_ok=True)
    m = run_one(scn, out, args, label, "wheatnav " + " ".join(sys.argv[1:]))
    print(summary_line(m))
    print(f"report: {out / 'index.html'}")
    return 0 if m.get("final_state") == "done" else 1


def cmd_simulate(args) -> int:
    return simulate_and_report(args, args.scenario, f"simulate {Path(args.scenario).name}")


def register(sub) -> None:
    p = sub.add_parser("simulate", help="simulate the harvest of a scenario file and write a report",
                       description="Closed-loop simulated harvest of a scenario: rendered camera frames, "
                                   "vision, navigator, vehicle model; writes an HTML report + metrics.json.")
    p.add_argument("--scenario", required=True, metavar="FILE", help="scenario TOML (see docs/scenario.md)")
    p.add_argument("--out", required=True, metavar="DIR", help="report folder")
    add_common(p)
    p.set_defaults(func=cmd_simulate)
