"""``wheatnav matrix --out DIR``: the scenario matrix with ONE profile and ONE navigation config.

Times of day 09:00 / 12:00 / 16:00, wheel slip 0 / 5 / 10 %, camera noise, GPS error 1-5 m,
all on the default field with the default vision profile and navigation config: nothing is
tuned between scenarios. Prints a markdown table and writes ``matrix.json`` plus one report
folder per scenario.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path

from wheatnav.atomic import write_text_atomic

# name -> scenario overrides (dotted keys). Only the world changes, never the navigator or vision.
MATRIX: dict[str, dict[str, object]] = {
    "t09_slip0_gps3": {"sun.time": "09:00"},
    "t12_slip0_gps3": {"sun.time": "12:00"},
    "t16_slip0_gps3": {"sun.time": "16:00"},
    "t12_slip5_gps3": {"sun.time": "12:00", "vehicle.slip": 0.05},
    "t12_slip10_gps3": {"sun.time": "12:00", "vehicle.slip": 0.10},
    "t12_noise2_gps3": {"sun.time": "12:00", "effects.noise": 2.0},
    "t09_slip10_gps1": {"sun.time": "09:00", "vehicle.slip": 0.10, "gps.error_m": 1.0},
    "t16_slip10_noise2_gps5": {"sun.time": "16:00", "vehicle.slip": 0.10, "effects.noise": 2.0,
                               "gps.error_m": 5.0},
    "t12_slip5_noise1_gps5_seed7": {"sun.time": "12:00", "vehicle.slip": 0.05, "effects.noise": 1.0,
                                    "gps.error_m": 5.0, "seed": 7},
}

COLUMNS = (("scenario", None), ("harvested", "harvested_fraction"), ("cut twice", "double_cut_fraction"),
           ("lat RMS cm", "lateral_error_rms_cm"), ("lat max cm", "lateral_error_max_cm"),
           ("EOF worst m", None), ("false EOF", "false_end_of_field"),
           ("boundary", "boundary_violations"), ("laps", "laps"), ("state", "final_state"),
           ("sim s", "sim_time_s"), ("wall s", "wall_time_s"))


def _one(name: str, overrides: dict, out: str, observer: str, extra: dict) -> tuple[str, dict]:
    from wheatnav.report import write_report
    from wheatnav.sim.harness import simulate
    from wheatnav.sim.scenario import load_scenario

    scn = load_scenario(None, {**extra, **overrides})
    res = simulate(scn, observer=observer)
    write_report(Path(out) / name, res, title=f"wheatnav matrix: {name}",
                 command=f"wheatnav matrix (scenario {name}: {json.dumps(overrides)})")
    return name, res.metrics


def markdown_table(results: dict[str, dict]) -> str:
    lines = ["| " + " | ".join(c for c, _ in COLUMNS) + " |", "|" + "---|" * len(COLUMNS)]
    for name, m in results.items():
        cells = []
        for col, key in COLUMNS:
            if col == "scenario":
                cells.append(name)
            elif col == "EOF worst m":
                e = m.get("end_of_field_errors_m") or []
                cells.append(f"{max(abs(x) for x in e):.2f}" if e else "n/a")
            else:
                v = m.get(key)
                if key in ("harvested_fraction", "double_cut_fraction") and v is not None:
                    cells.append(f"{100 * v:.2f} %")
                elif isinstance(v, float):
                    cells.append(f"{v:.1f}")
                else:
                    cells.append(str(v))
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def cmd_matrix(args) -> int:
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    names = list(MATRIX)
    if args.only:
        bad = [n for n in args.only if n not in MATRIX]
        if bad:
            raise ValueError(f"--only {', '.join(bad)}: unknown scenario; known: {', '.join(MATRIX)}")
        names = args.only
    from wheatnav.cli.simulate import parse_sets

    extra = parse_sets(args.set)
    t0 = time.perf_counter()
    results: dict[str, dict] = {}
    failed: dict[str, str] = {}
    jobs = max(1, min(args.jobs, len(names)))
    with ProcessPoolExecutor(max_workers=jobs) as ex:
        futs = {ex.submit(_one, n, MATRIX[n], str(out), args.observer, extra): n for n in names}
        for k, fut in enumerate(as_completed(futs), 1):
            n = futs[fut]
            try:
                _, m = fut.result()
                results[n] = m
                print(f"[{k}/{len(names)}] {n}: harvested {m['harvested_fraction']:.2%}, "
                      f"RMS {m['lateral_error_rms_cm']} cm, {m['final_state']} ({time.perf_counter() - t0:.0f} s)",
                      file=sys.stderr, flush=True)
            except Exception as exc:  # a bad scenario is reported, the batch goes on
                failed[n] = f"{type(exc).__name__}: {exc}"
                print(f"[{k}/{len(names)}] {n}: FAILED {failed[n]}", file=sys.stderr, flush=True)
    ordered = {n: results[n] for n in names if n in results}
    table = markdown_table(ordered)
    doc = {"scenarios": {n: {"overrides": MATRIX[n], "metrics": ordered.get(n), "error": failed.get(n)}
                         for n in names},
           "common_overrides": extra, "observer": args.observer, "wall_time_s": round(time.perf_counter() - t0, 1),
           "command": "wheatnav " + " ".join(sys.argv[1:])}
    write_text_atomic(out / "matrix.json", json.dumps(doc, indent=2) + "\n")
    write_text_atomic(out / "matrix.md", table + "\n")
    print(table)
    return 1 if failed else 0


def register(sub) -> None:
    p = sub.add_parser("matrix", help="run the scenario matrix (times, slip, camera noise, GPS error)",
                       description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--out", default="out/matrix", metavar="DIR", help="output folder (default: out/matrix)")
    p.add_argument("--jobs", type=int, default=max(1, min(2, os.cpu_count() or 1)),
                   help="parallel processes (default: 2 or the CPU count if smaller)")
    p.add_argument("--only", nargs="+", metavar="NAME", help="run only these scenarios")
    p.add_argument("--observer", choices=("vision", "truth"), default="vision",
                   help="vision (default) or the ground-truth observer (development)")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="scenario override applied to every scenario (e.g. field.length_m=10)")
    p.set_defaults(func=cmd_matrix)
