"""``wheatnav bench render|vision``: speed benchmarks that print ratios against a same-run reference."""

from __future__ import annotations

import importlib

# target name -> module with add_arguments(parser) and run(args) -> int
TARGETS = {
    "render": "wheatnav.sim.bench",
    "vision": "wheatnav.vision.bench",
}


def register(sub) -> None:
    p = sub.add_parser("bench", help="speed benchmarks (ratios against a reference measured in the same run)")
    bsub = p.add_subparsers(dest="target", metavar="TARGET", required=True)
    for name, modname in TARGETS.items():
        try:
            module = importlib.import_module(modname)
        except ModuleNotFoundError as exc:
            if exc.name != modname:
                raise
            continue
        bp = bsub.add_parser(name, help=(module.__doc__ or "").strip().splitlines()[0])
        module.add_arguments(bp)
        bp.set_defaults(func=module.run)
