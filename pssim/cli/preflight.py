"""``pssim preflight ROBOT --policy P --out DIR`` (:mod:`evaluation.preflight`)."""

from __future__ import annotations

import sys

from .common import add_workers_option, emit_json, positive_int


def cmd_preflight(args) -> int:
    from evaluation.preflight import preflight

    from .options import controller_arg
    s = preflight(args.robot, args.policy, args.out, seeds=args.seeds, suite=args.suite, n=args.n,
                  progress=not args.no_progress, log=lambda m: print(m, file=sys.stderr),
                  controller=controller_arg(args), workers=args.workers)
    if args.json:
        emit_json(s)
        return 0 if s["verdict"] == "ready" else 1
    print(s["verdict"])
    for f in s["findings"]:
        print(f"  [{f['severity']}] {f['section']}: {f['text']}")
    print(f"wrote {args.out}/report.html")
    return 0 if s["verdict"] == "ready" else 1


def register(sub) -> None:
    p = sub.add_parser("preflight", help="calibrate, validate, stress, export and firmware-check a policy on a robot",
                       description="Calibrate, validate (10 seeds, avoidance layer on), the default stress suite, "
                                   "export, firmware in the loop; one report.html with a plain verdict. Resumes "
                                   "after an interruption (rerun with the same --out). Time on 2 cores (--workers 2, 20 e-pucks, "
                                   "measured on a shared machine): --seeds 3 --suite quick about 3 min; --suite quick "
                                   "at 10 seeds about 6 min (the validation 3.5 min); the full check (10 seeds, the "
                                   "default suite of 330 runs) about 2 h, nearly all of it the suite (about 105 min, "
                                   "38 s of CPU per run). Exit 0 when ready, 1 otherwise.")
    p.add_argument("robot", help="a shipped robot's name or a URDF path")
    p.add_argument("--policy", help="policy JSON (default: the shipped policy)")
    from .options import add_controller_options

    add_controller_options(p)
    add_workers_option(p)
    p.add_argument("--out", required=True, metavar="DIR", help="output folder (rerun with the same one to resume)")
    p.add_argument("--seeds", type=positive_int("--seeds"), default=10, help="validation seeds (default 10)")
    p.add_argument("--suite", default="default", choices=["default", "quick"],
                   help="stress suite: default or quick (default: default)")
    p.add_argument("--n", type=positive_int("--n"), default=20, help="robots (default 20)")
    p.add_argument("--no-progress", action="store_true", help="no progress bars")
    p.add_argument("--json", action="store_true", help="print the summary as one JSON object")
    p.set_defaults(func=cmd_preflight)
