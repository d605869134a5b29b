"""``pssim reproduce calibrate``: the paper's reproduction suite (issue 9; :mod:`evaluation.reproduce`)."""

from __future__ import annotations

from ..errors import PssimError
from .common import add_workers_option, checked_number, emit_json, positive_int, seed_int
from .options import add_scheduler_option


def _names(text: str) -> list[str]:
    return [t.strip() for t in text.split(",") if t.strip()]


def _scale(args):
    """The study's scale from the options ``_common`` adds, ``--runs`` and ``--episodes``."""
    from evaluation.reproduce.calibrate import StudyScale

    return StudyScale(runs=args.runs, episodes=args.episodes, train_steps=args.train_steps, N=args.n,
                      seeds=args.seeds, steps=args.steps, workers=args.workers, seed=args.seed)


def cmd_calibrate(args) -> int:
    from evaluation.reproduce.calibrate import run_calibration

    summary = run_calibration(args.out, _scale(args), readings=args.readings, top=args.top, resume=args.resume,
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


def cmd_protocol(args) -> int:
    from evaluation.reproduce.protocol import run_protocol

    search_reading = label = None
    if args.search is not None:
        import json

        from evaluation.reproduce.holdout import best_reading, trial_reading

        row = best_reading(args.search, args.search_rank) if args.search_trial is None else \
            trial_reading(args.search, args.search_trial)
        search_reading, label = json.loads(row["reading"]), f"search trial {row['trial']}"
    s = run_protocol(args.out, _scale(args), reading=args.reading, search_reading=search_reading, reading_label=label,
                     resume=args.resume, force=args.force, progress=not args.no_progress, scheduler=args.scheduler,
                     precision=args.precision)
    if args.json:
        emit_json({k: s[k] for k in ("reading", "scale", "distributions", "shipped")})
        return 0
    d = s["distributions"]
    sc = s["scale"]
    print(f"protocol ({s['reading']}) -> {args.out}: {sc['runs']} runs x {sc['episodes']} episodes x "
          f"{sc['train_steps']} steps, N = {sc['N']}; every final H on {len(sc['eval_seeds'])} seeds")
    print("  median over runs [95% interval]")
    for k in ("entropy", "deterministic_rows", "state2_turn_deg", "state2_p", "state6_turn_deg", "state6_p",
              "polarization_aligned", "polarization_mean", "elongation_steady", "elongation_peak",
              "polarization_after_arrival", "first_arrival", "success", "score"):
        v = d[k]
        if v["median"] is None:
            print(f"  {k:<28s} -")
        else:
            print(f"  {k:<28s} {v['median']:.3f} [{v['lo']:.3f}, {v['hi']:.3f}]")
    print(f"  shipped by rule: run {s['shipped']['run']} ({s['shipped']['policy']})")
    return 0


def cmd_experiments(args) -> int:
    from evaluation.reproduce.experiments import load_plan, run_experiments

    plan = load_plan(args.plan)
    res = run_experiments(args.out, policies=args.policies, plan=plan, only=args.only, workers=args.workers,
                          resume=args.resume, progress=not args.no_progress)
    if args.json:
        emit_json(res)
        return 0
    print(f"experiments -> {args.out}: {', '.join(res['experiments']) or 'none finished'}; "
          f"distributions over runs in {args.out}/experiments.json")
    return 0


def cmd_publish(args) -> int:
    from evaluation.reproduce.experiments import publish as publish_experiments
    from evaluation.reproduce.protocol import publish

    given = [a for a in (args.protocol, args.experiments, args.search) if a is not None]
    if len(given) != 1:
        raise PssimError("reproduce publish: give one of --protocol DIR, --experiments DIR or --search DIR")
    if args.search is not None:
        from evaluation.reproduce.search_report import publish as publish_search

        files, src = publish_search(args.search, args.to, tables=args.tables), args.search
    elif args.protocol is not None:
        files, src = publish(args.protocol, args.to, args.earlier_learning), args.protocol
    else:
        files, src = publish_experiments(args.experiments, args.to), args.experiments
    if args.json:
        emit_json({"from": str(src), "to": str(args.to), "files": [str(f) for f in files]})
        return 0
    print(f"published {len(files)} files from {src} to {args.to}")
    return 0


def cmd_compare(args) -> int:
    from evaluation.reproduce.compare import compare_per_run, markdown

    rows = compare_per_run(args.reference, args.other, alpha=args.alpha)
    if args.json:
        emit_json({"reference": str(args.reference), "other": str(args.other), "alpha": args.alpha,
                   "figures": rows, "differ": [r["figure"] for r in rows if r["differs"]]})
        return 0
    print(markdown(rows))
    differ = [r["figure"] for r in rows if r["differs"]]
    print(f"\n{len(differ)} of {len(rows)} figures differ (Holm-adjusted Mann-Whitney p < {args.alpha})"
          + (f": {', '.join(differ)}" if differ else ""))
    return 0


def cmd_report(args) -> int:
    from evaluation.reproduce.report import build_report

    res = build_report(args.calibration, args.protocol, args.queue, out=args.out, experiments=args.experiments,
                       moderate=args.moderate, notes=args.notes, search=args.search, holdout=args.holdout,
                       tables=args.tables, search_protocol=args.search_protocol)
    if args.json:
        inputs = {k: getattr(args, k) for k in ("calibration", "protocol", "queue", "experiments", "moderate", "notes",
                                               "search", "holdout", "tables", "search_protocol") if getattr(args, k) is not None}
        emit_json({"out": str(args.out), "inputs": inputs, "chars": len(res) if isinstance(res, str) else None})
        return 0
    print(f"wrote {args.out}")
    return 0


def _common(c) -> None:
    c.add_argument("--out", required=True, metavar="DIR", help="output folder (new or empty, unless --force/--resume)")
    c.add_argument("--train-steps", type=positive_int("--train-steps"), default=10000,
                   help="steps per training episode (default 10000, the paper's)")
    c.add_argument("--n", type=positive_int("--n"), default=50, help="agents (default 50)")
    c.add_argument("--seeds", type=positive_int("--seeds"), default=10, help="evaluation seeds per run (default 10)")
    c.add_argument("--steps", type=positive_int("--steps"), default=10000, help="evaluation steps (default 10000)")
    c.add_argument("--seed", type=seed_int("--seed"), default=0, help="training seed (default 0)")
    add_workers_option(c, "parallel processes")
    c.add_argument("--resume", action="store_true", help="continue the trainings in --out")
    c.add_argument("--force", action="store_true", help="replace a previous result in --out")
    c.add_argument("--no-progress", action="store_true", help="no progress bars")
    c.add_argument("--json", action="store_true", help="print one JSON summary")
    add_scheduler_option(c)


def register(sub) -> None:
    p = sub.add_parser("reproduce", help="the paper's reproduction suite: calibrate the lost numbers")
    rsub = p.add_subparsers(dest="reproduce_command", metavar="STEP")
    c = rsub.add_parser("calibrate", help="train and score every reading of the paper's lost numbers")
    _common(c)
    c.add_argument("--readings", type=_names, metavar="A,B", help="only these readings (default: all)")
    c.add_argument("--runs", type=positive_int("--runs"), default=4, help="training runs per reading (default 4)")
    c.add_argument("--episodes", type=positive_int("--episodes"), default=1000, help="episodes per run (default 1000)")
    c.add_argument("--top", type=int, default=3, help="readings that get stage 2 (default 3; 0 = none)")
    c.set_defaults(func=cmd_calibrate)
    r = rsub.add_parser("protocol", help="the paper's protocol (30 x 5000 x 10,000 steps), every run evaluated")
    _common(r)
    r.add_argument("--reading", metavar="NAME", help="a calibration reading (default: the paper preset as it is)")
    r.add_argument("--search", metavar="DIR", help="the best reading of a `reproduce search` folder by its fixed rule")
    r.add_argument("--search-rank", type=int, default=0, help="with --search: which reading (0 = the best)")
    r.add_argument("--search-trial", type=int, help="with --search: the reading of this trial number (frozen)")
    r.add_argument("--runs", type=positive_int("--runs"), default=30, help="training runs (default 30)")
    r.add_argument("--episodes", type=positive_int("--episodes"), default=5000, help="episodes per run (default 5000)")
    r.add_argument("--precision", choices=["float64", "float32"],
                   help="the training's fast-path arithmetic (default: the reading's, float64); evaluation is float64")
    r.set_defaults(func=cmd_protocol)
    x = rsub.add_parser("experiments", help="the paper's other experiments with the adopted reading (plan.toml), "
                                            "distributions over runs")
    x.add_argument("--out", required=True, metavar="DIR", help="output folder: one subfolder per experiment")
    x.add_argument("--policies", metavar="DIR", help="a protocol's policies/ folder (the frozen experiments use every one)")
    x.add_argument("--plan", metavar="TOML", help="the experiment plan (default: evaluation/reproduce/plan.toml)")
    x.add_argument("--only", type=_names, metavar="A,B", help="only these experiments (default: all in the plan)")
    add_workers_option(x, "parallel processes")
    x.add_argument("--resume", action="store_true", help="skip the experiments that finished in --out")
    x.add_argument("--no-progress", action="store_true", help="no progress bars")
    x.add_argument("--json", action="store_true", help="print the distributions as JSON")
    x.set_defaults(func=cmd_experiments)
    u = rsub.add_parser("publish", help="copy a protocol's small results (summaries, figures, final policies) for "
                                        "committing; never the raw training folder")
    u.add_argument("--protocol", metavar="DIR", help="a reproduce protocol output folder")
    u.add_argument("--experiments", metavar="DIR", help="a reproduce experiments output folder")
    u.add_argument("--search", metavar="DIR", help="a reproduce search folder (its study, tables and best policies)")
    u.add_argument("--tables", metavar="DIR", help="with --search: a `reproduce tables` folder; each best reading's "
                                                   "distance to the nearest rule table")
    u.add_argument("--to", required=True, metavar="DIR", help="where to put them (docs/results/protocol)")
    u.add_argument("--earlier-learning", metavar="CSV", help="an earlier stage's learning.csv to join in front")
    u.add_argument("--json", action="store_true", help="print one JSON object on stdout: the files published")
    u.set_defaults(func=cmd_publish)
    q = rsub.add_parser("compare", help="two protocols' per-run figures compared (medians, Mann-Whitney and KS "
                                        "p-values, Holm-adjusted over the figures)")
    q.add_argument("reference", metavar="REFERENCE", help="the reference protocol's folder (or its per_run.csv)")
    q.add_argument("other", metavar="OTHER", help="the protocol compared with it")
    q.add_argument("--alpha", type=checked_number("--alpha", float, lambda v: 0 < v < 1, "a number in (0, 1)",
                                                  "a number"), default=0.05, help="family-wise level for 'differs' (default 0.05)")
    q.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    q.set_defaults(func=cmd_compare)
    from .reproduce_search import add_parser as add_search
    from .reproduce_tables import add_parser as add_tables

    add_search(rsub)
    add_tables(rsub)
    w = rsub.add_parser("report", help="REPRODUCTION.md from the calibration, protocol and queue results")
    w.add_argument("--calibration", required=True, metavar="PATH", help="calibration folder or calibration.json")
    w.add_argument("--protocol", metavar="PATH", help="protocol folder or protocol.json")
    w.add_argument("--queue", metavar="PATH", help="queue experiment folder or summary.json")
    w.add_argument("--notes", metavar="MD", help="a Markdown file of written findings to include (why claims fail)")
    w.add_argument("--experiments", metavar="DIR", help="`reproduce experiments` folder (its experiments.json)")
    w.add_argument("--moderate", metavar="PATH", help="protocol result at the experiments' training scale (the "
                                                      "moderate m = 15 / balanced reference of the contrast claims)")
    w.add_argument("--search", metavar="PATH", help="`reproduce search` folder or its search.json (section 0)")
    w.add_argument("--holdout", metavar="PATH", help="`reproduce holdout` folder or its holdout.json")
    w.add_argument("--search-protocol", metavar="PATH", help="the protocol of the search's best reading "
                                                            "(`reproduce protocol --search`): section 0's verdicts")
    w.add_argument("--tables", metavar="PATH", help="`reproduce tables` folder or its tables.json")
    w.add_argument("--out", default="REPRODUCTION.md", help="the Markdown file to write (default REPRODUCTION.md)")
    w.add_argument("--json", action="store_true", help="print one JSON object on stdout: what was written from what")
    w.set_defaults(func=cmd_report)
    p.set_defaults(func=lambda args: (p.print_help(), 2)[1])
