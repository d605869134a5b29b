"""``pssim reproduce tables``: which mirror-symmetric rule tables give the paper's figures
(issue 21, item 2; :mod:`evaluation.reproduce.tables`).

Wired in by ``pssim/cli/reproduce.py``: ``add_parser(rsub)`` adds the ``tables`` step to
the ``reproduce`` subparsers. Until then it runs as
``python -m pssim.cli.reproduce_tables --out DIR ...``.
"""

from __future__ import annotations

import argparse
import sys

from .common import add_workers_option, emit_json, positive_int, seed_int


def _eps_list(text: str) -> list[float]:
    try:
        vals = [float(t) for t in text.split(",") if t.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"--eps must be numbers separated by commas, got {text!r}") from None
    if not vals or any(not (0.0 <= v < 1.0) for v in vals):
        raise argparse.ArgumentTypeError(f"--eps values must lie in [0, 1), got {text!r}")
    return vals


def _odd_m(text: str) -> int:
    try:
        m = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"--m must be an integer, got {text!r}") from None
    if m < 3 or m % 2 == 0:
        raise argparse.ArgumentTypeError(f"--m must be an odd integer >= 3, got {m}")
    return m


def cmd_tables(args) -> int:
    from evaluation.reproduce.tables import TableSearchSettings, run_table_search

    settings = TableSearchSettings(m=args.m, seeds=args.seeds, steps=args.steps, screen_seeds=args.screen_seeds,
                                   screen_steps=args.screen_steps, samples=args.samples, starts=args.starts,
                                   passes=args.passes, finalists=args.finalists, eps_values=tuple(args.eps),
                                   N=args.n, seed=args.seed)
    s = run_table_search(args.out, settings, workers=args.workers, progress=not args.no_progress,
                         resume=args.resume, force=args.force)
    if args.json:
        emit_json({"scale": s["scale"], "budget": s["budget"],
                   "best": [{k: r[k] for k in ("rank", "actions4", "eps", "objective", "groups", "figures")}
                            for r in s["best"]],
                   "pareto_front": [{"rank": r["rank"], "actions4": r["actions4"], "eps": r["eps"]}
                                    for r in s["pareto_front"]]})
        return 0
    b = s["budget"]
    print(f"tables -> {args.out}: {b['deterministic_tables_explored']} of {b['space']} deterministic tables explored "
          f"({100 * b['coverage']:.1f}%), {sum(b['rollouts_per_stage'].values())} rollouts, "
          f"{b['wall_seconds'] / 60:.1f} min")
    for r in s["best"]:
        g = r["groups"]
        turns = "/".join(f"{t:+g}" for t in r["turns_deg"][:4])
        print(f"  {r['rank']:>2d}. actions {tuple(r['actions4'])} (turns {turns} deg) eps {r['eps']:g}: objective "
              f"{r['objective']:.3f}  " + "  ".join(f"{k} {v:.2f}" for k, v in g.items())
              + ("  [front]" if r["pareto"] else ""))
    print(f"  table: {args.out}/tables.md")
    return 0


def add_parser(rsub) -> argparse.ArgumentParser:
    """Add ``tables`` to the ``reproduce`` subparsers; returns the new parser."""
    t = rsub.add_parser("tables", help="search mirror-symmetric rule tables for the ones that give the paper's "
                                       "figures (screen, local search, full-scale re-score)")
    t.add_argument("--out", required=True, metavar="DIR", help="output folder (new or empty, unless --force/--resume)")
    t.add_argument("--m", type=_odd_m, default=15, help="actions (odd; default 15, the paper's)")
    t.add_argument("--n", type=positive_int("--n"), default=None, help="agents (default: the paper preset's 50)")
    t.add_argument("--seeds", type=positive_int("--seeds"), default=10,
                   help="final-stage rollout seeds per table (default 10)")
    t.add_argument("--steps", type=positive_int("--steps"), default=10000,
                   help="final-stage rollout steps (default 10000)")
    t.add_argument("--screen-seeds", type=positive_int("--screen-seeds"), default=2,
                   help="screening and local-search rollout seeds per table (default 2)")
    t.add_argument("--screen-steps", type=positive_int("--screen-steps"), default=None,
                   help="screening and local-search rollout steps (default: --steps)")
    t.add_argument("--samples", type=positive_int("--samples"), default=2000,
                   help="deterministic tables sampled uniformly for the screen (default 2000)")
    t.add_argument("--starts", type=int, default=8, help="best screened tables the local search starts from "
                                                         "(default 8; 0 = no local search)")
    t.add_argument("--passes", type=int, default=4, help="coordinate-descent passes at most (default 4)")
    t.add_argument("--finalists", type=positive_int("--finalists"), default=12,
                   help="best deterministic tables re-scored at every eps in the final stage (default 12)")
    t.add_argument("--eps", type=_eps_list, default=[0.0, 0.01, 0.05], metavar="E,E",
                   help="near-deterministic mixing weights of the final stage (default 0,0.01,0.05)")
    add_workers_option(t, "parallel processes")
    t.add_argument("--seed", type=seed_int("--seed"), default=0, help="sampling seed of the screen (default 0)")
    t.add_argument("--resume", action="store_true", help="continue a search in --out from its evaluated.jsonl")
    t.add_argument("--force", action="store_true", help="replace a previous result in --out")
    t.add_argument("--no-progress", action="store_true", help="no progress bars")
    t.add_argument("--json", action="store_true", help="print one JSON summary")
    t.set_defaults(func=cmd_tables)
    return t


def main(argv: list[str] | None = None) -> int:
    """Run the step on its own (before ``reproduce.py`` wires it in)."""
    from ..errors import PssimError

    parser = argparse.ArgumentParser(prog="pssim reproduce")
    rsub = parser.add_subparsers(dest="reproduce_command")
    add_parser(rsub)
    args = parser.parse_args(["tables"] + list(sys.argv[1:] if argv is None else argv))
    try:
        return args.func(args)
    except PssimError as exc:
        print(f"pssim: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
