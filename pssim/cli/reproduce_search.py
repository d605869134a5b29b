"""``pssim reproduce search``: the multi-fidelity reading search (issue 21; :mod:`evaluation.reproduce.search`)."""

from __future__ import annotations

from .common import add_workers_option, emit_json, positive_float, positive_int, seed_int
from .options import add_scheduler_option


def cmd_search(args) -> int:
    from evaluation.reproduce.search import TrialScale, run_search
    from evaluation.reproduce.search_report import write_report

    if args.report_only:
        s = write_report(args.out, tables=args.tables)
    else:
        s = run_search(args.out, TrialScale(N=args.n, train_steps=args.train_steps, eval_steps=args.steps,
                                            precision=args.precision),
                       trials=args.trials, hours=args.hours, workers=args.workers, seed=args.seed,
                       resume=args.resume, force=args.force, progress=not args.no_progress, scheduler=args.scheduler)
    if args.json:
        emit_json(s)
        return 0
    cov = s["coverage"]
    print(f"reproduce search -> {args.out}: trials {cov['trials']}, {cov['cpu_hours']:.2f} CPU-hours, "
          f"highest rung {s['highest_rung']}")
    for r in s["best"][:3]:
        print(f"  trial {r['trial']}: objective {r['objective']:.3f}  " +
              "  ".join(f"{k} {r.get(k):.2f}" for k in ("polarization_mean", "polarization_after_arrival",
                                                         "entropy", "elongation_peak") if r.get(k) is not None))
    print(f"  table: {args.out}/search.md; resume: pssim reproduce search --resume --out {args.out}")
    return 0


def cmd_holdout(args) -> int:
    from evaluation.reproduce.holdout import run_holdout

    s = run_holdout(args.search, args.out, rank=args.rank, trial=args.trial, policies=args.policies,
                    workers=args.workers, force=args.force,
                    resume=args.resume, progress=not args.no_progress,
                    only=[t.strip() for t in args.only.split(",")] if args.only else None)
    if args.json:
        emit_json(s)
        return 0
    print(f"held-out claims for trial {s['trial']} -> {args.out}/holdout.md")
    for c in s["claims"]:
        print(f"  {c['verdict']:<15s} {c['section']}: {c['claim']}")
    return 0


def add_parser(rsub) -> None:
    s = rsub.add_parser("search", help="a multi-fidelity Bayesian search (Optuna TPE, successive halving) over "
                                       "the lost numbers and the training readings; resumable (SQLite study)")
    s.add_argument("--out", required=True, metavar="DIR", help="output folder (new or empty, unless --force/--resume)")
    s.add_argument("--trials", type=positive_int("--trials"), default=200,
                   help="stop when this many trials have finished, pruned or complete (default 200)")
    s.add_argument("--hours", type=positive_float("--hours"), default=2.0,
                   help="stop starting trials after this wall time (default 2)")
    add_workers_option(s, "parallel trials")
    s.add_argument("--seed", type=seed_int("--seed"), default=0, help="the sampler's seed (default 0)")
    s.add_argument("--n", type=positive_int("--n"), default=None, help="agents (default: the paper's 50)")
    s.add_argument("--train-steps", type=positive_int("--train-steps"), default=None,
                   help="steps per training episode (default: the paper's 10000)")
    s.add_argument("--steps", type=positive_int("--steps"), default=None, help="evaluation steps (default 10000)")
    s.add_argument("--precision", choices=["float64", "float32"], default=None,
                   help="the trials' training arithmetic (default float64; float32 is x1.2-1.3 faster and gave "
                        "the float64 protocol's figures, docs/results/protocol_float32_h64); --resume needs the "
                        "search's own")
    s.add_argument("--resume", action="store_true", help="continue the study in --out (killed trials run again)")
    s.add_argument("--force", action="store_true", help="replace a previous search in --out")
    s.add_argument("--report-only", action="store_true", help="only rewrite trials.csv, search.json and search.md")
    s.add_argument("--tables", metavar="DIR", help="with --report-only: a `reproduce tables` folder; each best "
                                                   "reading's distance to the nearest rule table")
    s.add_argument("--no-progress", action="store_true", help="no progress bar")
    s.add_argument("--json", action="store_true", help="print the summary as JSON")
    add_scheduler_option(s)
    s.set_defaults(func=cmd_search)
    h = rsub.add_parser("holdout", help="the claims kept out of the search's objective (noise, targets, group "
                                        "size, granularity) for the search's best reading")
    h.add_argument("--search", required=True, metavar="DIR", help="a reproduce search folder")
    h.add_argument("--out", required=True, metavar="DIR", help="output folder (new or empty, unless --force)")
    h.add_argument("--rank", type=int, default=0, help="which reading by the search's rule (0 = the best)")
    h.add_argument("--trial", type=int, help="the reading of this trial number instead of --rank")
    h.add_argument("--policies", metavar="DIR", help="that reading's policies (a protocol's train/ folder) instead "
                                                     "of the trial's own")
    h.add_argument("--only", metavar="A,B", help="only these experiments (noise, targets, scale, granularity)")
    add_workers_option(h, "parallel processes")
    h.add_argument("--resume", action="store_true", help="skip the experiments that finished in --out")
    h.add_argument("--force", action="store_true", help="replace a previous result in --out")
    h.add_argument("--no-progress", action="store_true", help="no progress bars")
    h.add_argument("--json", action="store_true", help="print the summary as JSON")
    h.set_defaults(func=cmd_holdout)
