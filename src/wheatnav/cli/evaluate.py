"""``wheatnav evaluate``: mask quality (IoU per time/condition group, rejection of non-crop classes,
end-of-field accuracy) on labelled datasets, beside two baselines."""

from __future__ import annotations

import json
import sys

from wheatnav.vision.evaluate import PERTURBATIONS, evaluate_dirs, markdown_table
from wheatnav.vision.profile import load_profile


def register(sub) -> None:
    p = sub.add_parser("evaluate", help="score the vision pipeline on labelled datasets (wheatnav render output)",
                       description=(__doc__ or "").strip())
    p.add_argument("datasets", nargs="*", metavar="DATASET_DIR", help="folders of <stem>.png + <stem>_mask.png")
    p.add_argument("--make-set", metavar="DIR", default=None,
                   help="first render the vision evaluation set into DIR (times 09:00-16:00 and the "
                        "condition presets, frames along the crop edge with end-of-field labels), then score it")
    p.add_argument("--seed", type=int, default=0, help="seed of --make-set")
    p.add_argument("--worlds", type=int, default=2, help="--make-set: fields per condition (default 2)")
    p.add_argument("--frames-per-world", type=int, default=8, help="--make-set: frames per field (default 8)")
    p.add_argument("--profile", default=None, help="vision profile TOML (default: embedded default)")
    p.add_argument("--json", action="store_true", help="print the summary as one JSON object")
    p.add_argument("--frames", action="store_true", help="also print one line per frame (IoU per method)")
    p.add_argument("--perturb", action="append", default=[], metavar="NAME",
                   help="also score frames under an image perturbation (repeatable; 'all' for every one): "
                        + ", ".join(PERTURBATIONS))
    p.add_argument("--perturb-every", type=int, default=1, metavar="K",
                   help="perturb every K-th frame only (default 1)")
    p.set_defaults(func=run)


def run(args) -> int:
    prof = load_profile(args.profile)
    if args.make_set:
        from wheatnav.vision.evalset import make_eval_set

        if args.worlds < 1 or args.frames_per_world < 1:
            raise ValueError("--worlds and --frames-per-world must be >= 1")
        n = make_eval_set(args.make_set, args.seed, args.frames_per_world, args.worlds,
                          log=lambda m: print(m, file=sys.stderr))
        print(f"wrote {n} frames to {args.make_set}", file=sys.stderr)
        args.datasets = [args.make_set, *args.datasets]
    if not args.datasets:
        raise ValueError("give DATASET_DIR(s) or --make-set DIR")

    def err(path, exc):
        msg = str(exc) if str(path) in str(exc) else f"{path}: {exc}"
        print(f"wheatnav evaluate: error: {msg}", file=sys.stderr, flush=True)

    perturb = list(PERTURBATIONS) if "all" in args.perturb else args.perturb
    summary, results, bad = evaluate_dirs(args.datasets, prof, on_error=err, perturb=perturb,
                                          every=args.perturb_every)
    if args.frames:
        for r in results:
            print(json.dumps({"image": r.name, "groups": r.groups, "iou": {k: round(v, 4) for k, v in r.iou.items()},
                              "end_label": r.end_label, "end_pred": r.end_pred}))
    if args.json:
        print(json.dumps(summary))
    else:
        print(markdown_table(summary))
    if not results:
        print(f"wheatnav evaluate: error: {', '.join(map(str, args.datasets))}: no labelled frames "
              "(<stem>.png with <stem>_mask.png) found", file=sys.stderr)
        return 1
    return 1 if bad else 0
