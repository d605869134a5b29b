"""``pssim stress``: a policy on robots under a suite of perturbations, with pass/fail curves."""

from __future__ import annotations

import json
import sys

from ..errors import PssimError
from .common import add_workers_option, positive_int
from .options import add_scheduler_option


def _cmd_stress(args) -> int:
    from .robots import need_physics

    from evaluation.stress.suite import load_suite, suites_text

    if args.show_suite:
        print(suites_text(args.show_suite), end="")
        return 0
    if args.out is None:
        raise PssimError("stress needs --out DIR (or --show-suite NAME)")
    if args.quick and args.suite not in (None, "quick"):
        raise PssimError(f"--quick runs the quick suite; it cannot be combined with --suite {args.suite}")
    need_physics()
    from evaluation.stress import stress

    from .validate import decider_arg, safety_arg

    policy = decider_arg(args)
    suite = load_suite("quick" if args.quick else (args.suite or "default"))
    report = stress(policy, args.robot, suite, seeds=args.seeds, n=args.n, steps=args.steps, out_dir=args.out,
                    workers=args.workers, scheduler=args.scheduler, progress=not (args.no_progress or args.json),
                    force=args.force, resume=args.resume, safety=safety_arg(args), firmware=args.firmware)
    if args.json:
        print(json.dumps({"out": args.out, "summary": report["summary"], "safety": report["safety"]["line"], "files": report.get("files"),
                          "wall_s": report["wall_s"], "cost": report["cost"],
                          "perturbations": [{"name": p["name"], "levels": p["levels"], "outcomes": p["outcomes"],
                                             "tolerated": p["curve"]["tolerated"], "fails_at": p["curve"]["fails_at"],
                                             "failing_checks": p["failing_checks"]}
                                            for p in report["perturbations"]]}))
    else:
        print(report["summary"])
        print(f"report in {args.out}/stress.md ({report['wall_s']:.0f} s)", file=sys.stderr)
    return 0


def register(subparsers) -> None:
    p = subparsers.add_parser("stress", help="a policy on robots under perturbations (perception, actuation, "
                                             "faults, arena): pass/fail curves per perturbation")
    p.add_argument("--policy", help="policy file (default: the shipped policy)")
    from .options import add_controller_options
    from .validate import add_safety_options

    add_controller_options(p)
    add_safety_options(p, "off, as the published suite baselines")
    p.add_argument("--robot", default="epuck", help="shipped robot name or URDF path (default epuck)")
    p.add_argument("--suite", help="a shipped suite (default, quick) or a suite TOML file (default: default)")
    p.add_argument("--quick", action="store_true", help="the quick suite (2 perturbations x 2 levels, 8 robots, "
                                                        "3 seeds: about a minute)")
    p.add_argument("--show-suite", metavar="NAME", help="print a shipped suite's TOML (to copy and edit) and exit")
    p.add_argument("--seeds", type=positive_int("--seeds"), help="seeds 0..S-1 (default: the suite's, 10)")
    p.add_argument("--n", type=positive_int("--n"), help="robots (default: the suite's, 20)")
    p.add_argument("--steps", type=positive_int("--steps"),
                   help="control steps (default: the suite's, else twice what the twin needs to arrive)")
    p.add_argument("--out", help="output folder (must be empty unless --force)")
    p.add_argument("--force", action="store_true", help="write into a non-empty pssim output folder")
    p.add_argument("--resume", action="store_true",
                   help="go on with an interrupted suite in --out (same arguments): only the runs without a "
                        "file in OUT/runs/ run")
    add_workers_option(p)
    add_scheduler_option(p)
    p.add_argument("--json", action="store_true", help="print one machine-readable summary on stdout")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=_cmd_stress)
