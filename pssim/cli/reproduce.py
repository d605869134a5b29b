"""``pssim reproduce calibrate``: the paper's reproduction suite (issue 9; :mod:`evaluation.reproduce`)."""

from __future__ import annotations

import argparse

from .common import emit_json, positive_int
from .core import add_scheduler_option


def _names(text: str) -> list[str]:
    return [t.strip() for t in text.split(",") if t.strip()]


def cmd_calibrate(args) -> int:
    from evaluation.reproduce.calibrate import run_calibration

    summary = run_calibration(args.out, readings=args.readings, runs=args.runs, episodes=args.episodes,
                              train_steps=args.train_steps, N=args.n, seeds=args.seeds, steps=args.steps,
                              top=args.top, workers=args.workers, seed=args.seed, resume=args.resume,
                              force=args.force, progress=not args.no_progress, scheduler=args.scheduler)
    if args.json:
        emit_json({"adopted": summary["adopted"], "scale": summary["scale"],
                   "scores": {t["reading"]: t["score_all"] for t in summary["readings"]}})
        return 0
    print(f"calibration -> {args.out} (adopted: {summary['adopted']})")
    for t in summary["readings"]:
        s2 = t.get("score_stage2")
        print(f"  {t['reading']:<18s} score {t['score_all']:.3f}  stage 1 {t['score_stage1']:.3f}"
              + (f"  stage 2 {s2:.3f}" if s2 is not None else ""))
    print(f"  table: {args.out}/calibration.md")
    return 0


def register(sub) -> None:
    p = sub.add_parser("reproduce", help="the paper's reproduction suite: calibrate the lost numbers")
    rsub = p.add_subparsers(dest="reproduce_command", metavar="STEP")
    c = rsub.add_parser("calibrate", help="train and score every reading of the paper's lost numbers")
    c.add_argument("--out", required=True, metavar="DIR", help="output folder (new or empty, unless --force/--resume)")
    c.add_argument("--readings", type=_names, metavar="A,B", help="only these readings (default: all)")
    c.add_argument("--runs", type=positive_int("--runs"), default=4, help="training runs per reading (default 4)")
    c.add_argument("--episodes", type=positive_int("--episodes"), default=1000, help="episodes per run (default 1000)")
    c.add_argument("--train-steps", type=positive_int("--train-steps"), default=10000,
                   help="steps per training episode (default 10000, the paper's)")
    c.add_argument("--n", type=positive_int("--n"), default=50, help="agents (default 50)")
    c.add_argument("--seeds", type=positive_int("--seeds"), default=10, help="evaluation seeds per run (default 10)")
    c.add_argument("--steps", type=positive_int("--steps"), default=10000, help="evaluation steps (default 10000)")
    c.add_argument("--top", type=int, default=3, help="readings that get stage 2 (default 3; 0 = none)")
    c.add_argument("--seed", type=int, default=0, help="training seed (default 0)")
    c.add_argument("--workers", type=positive_int("--workers"), default=2, help="parallel processes (default 2)")
    c.add_argument("--resume", action="store_true", help="continue the trainings in --out")
    c.add_argument("--force", action="store_true", help="replace a previous calibration in --out")
    c.add_argument("--no-progress", action="store_true", help="no progress bars")
    c.add_argument("--json", action="store_true", help="print one JSON summary")
    add_scheduler_option(c)
    c.set_defaults(func=cmd_calibrate)
    p.set_defaults(func=lambda args: (p.print_help(), 2)[1])
    c.set_defaults(func=cmd_calibrate)
