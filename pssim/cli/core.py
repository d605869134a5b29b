"""Core subcommands: ``train``, ``evaluate``, ``inspect``, ``bench``, ``presets``."""

from __future__ import annotations

import shlex
import sys
from pathlib import Path
from typing import Any

from ..config import Config, ConfigError, load_preset, preset_names
from .common import emit_json as _emit_json, positive_int as _positive_int
from ..errors import PssimError
from ..fileio import prepare_output_dir
from ..policy import Policy, default_policy_path, load_policy


class OutputExistsError(PssimError):
    """An output file exists (and --force was not given) or cannot be written."""


def _command_line() -> str:
    return "pssim " + " ".join(shlex.quote(a) for a in sys.argv[1:])


def add_scheduler_option(p) -> None:
    p.add_argument("--scheduler", metavar="ADDRESS",
                   help="run on a dask.distributed cluster: 'local' or a scheduler address such as "
                        "tcp://host:8786 (needs pssim[cluster]; workers need pssim and a shared --out)")


def add_scenario_overrides(p) -> None:
    g = p.add_argument_group("scenario and agent overrides")
    g.add_argument("--n", type=int, help="group size N")
    g.add_argument("--k", type=int, help="neighbours k")
    g.add_argument("--m", type=int, help="number of actions m (odd)")
    g.add_argument("--dtheta", type=float, help="steering unit, degrees")
    g.add_argument("--theta-max", type=float, help="largest turn in degrees; sets dtheta = theta_max / ((m-1)/2)")
    g.add_argument("--theta-th", type=float, help="percept threshold, degrees")
    g.add_argument("--eta", type=float, help="glow damping eta")
    g.add_argument("--gamma", type=float, help="forgetting gamma")
    g.add_argument("--w-d", type=float, help="distance reward weight")
    g.add_argument("--w-o", type=float, help="orientation reward weight")
    g.add_argument("--reward-aggregation", choices=["sum", "mean"], help="sum or mean of R_i g_i over agents")
    g.add_argument("--sigma", type=float, help="sensory noise, degrees")
    g.add_argument("--steps", type=int, help="steps per episode / rollout")
    g.add_argument("--target", type=float, nargs=2, metavar=("X", "Y"), help="target position")
    g.add_argument("--target-velocity", type=float, nargs=2, metavar=("VX", "VY"), help="target velocity")
    g.add_argument("--r0", type=float, help="start disc radius")


def apply_overrides(cfg: Config, args) -> Config:
    agent: dict[str, Any] = {}
    scen: dict[str, Any] = {}
    for opt, key in (("k", "k"), ("m", "m"), ("dtheta", "dtheta_deg"), ("theta_th", "theta_th_deg"), ("eta", "eta"),
                     ("gamma", "gamma"), ("w_d", "w_d"), ("w_o", "w_o"),
                     ("reward_aggregation", "reward_aggregation"), ("sigma", "sigma_deg")):
        val = getattr(args, opt, None)
        if val is not None:
            agent[key] = val
    if getattr(args, "theta_max", None) is not None:
        m = agent.get("m", cfg.agent.m)
        if m < 3:
            raise ConfigError("--theta-max needs m >= 3")
        agent["dtheta_deg"] = args.theta_max / ((m - 1) / 2)
    for opt, key in (("n", "N"), ("steps", "steps"), ("r0", "R0")):
        val = getattr(args, opt, None)
        if val is not None:
            scen[key] = val
    if getattr(args, "target", None):
        scen["target"] = list(args.target)
    if getattr(args, "target_velocity", None):
        scen["target_velocity"] = list(args.target_velocity)
    return cfg.replace(agent=agent, scenario=scen)


# -- train --------------------------------------------------------------------------------
def cmd_train(args) -> int:
    from ..training import train

    cfg = load_preset(args.preset)
    cfg = apply_overrides(cfg, args)
    tr: dict[str, Any] = {}
    for opt, key in (("runs", "runs"), ("episodes", "episodes"), ("seed", "seed"),
                     ("checkpoint_every", "checkpoint_every")):
        val = getattr(args, opt)
        if val is not None:
            tr[key] = val
    if args.snapshots is not None:
        tr["snapshots"] = args.snapshots
    cfg = cfg.replace(training=tr)
    executor = None
    if args.scheduler:
        from functools import partial

        from evaluation.parallel import dask_map
        executor = partial(dask_map, address=args.scheduler, workers=args.workers)
    summary = train(cfg, args.out, workers=args.workers, resume=args.resume, force=args.force,
                    backend=args.backend, command=_command_line(), progress=not args.no_progress,
                    executor=executor)
    try:  # learning curves of every run, where matplotlib is installed
        from evaluation.figures import plot_training
    except ImportError:
        pass
    else:
        out = Path(args.out)
        plot_training(sorted(out.glob("run_*/log.csv")), out / "training.png")
        summary["training_png"] = str(out / "training.png")
    if args.json:
        _emit_json(summary)
    else:
        print(f"trained {summary['runs']} run(s) x {summary['episodes']} episodes in {summary['wall_seconds']:.1f} s "
              f"-> {args.out}")
        for r in summary["per_run"]:
            print(f"  run {r['run']:3d}: entropy {r['entropy']:.3f}  certainty {r['certainty']:.3f}  "
                  f"deterministic rows {r['deterministic_rows']}  {Path(args.out) / r['policy']}")
    return 0


# -- evaluate -----------------------------------------------------------------------------
def _policy_arg(path: str | None) -> Policy:
    pol = load_policy(path)
    pol.provenance.setdefault("source", str(path) if path else f"shipped default ({default_policy_path().name})")
    return pol


def cmd_evaluate(args) -> int:
    from evaluation.evaluate import evaluate_policy

    policy = _policy_arg(args.policy)
    cfg = load_preset(args.preset)
    cfg = apply_overrides(cfg, args)
    steps = args.steps or cfg.scenario.steps
    if policy.k >= cfg.scenario.N:
        raise ConfigError(f"the policy uses k = {policy.k} neighbours, more than N - 1 = {cfg.scenario.N - 1}")
    out = Path(args.out)
    prepare_output_dir(out, args.force)
    sigma = args.sigma if args.sigma is not None else cfg.agent.sigma_deg
    from evaluation.parallel import use_scheduler

    with use_scheduler(args.scheduler):
        summary = evaluate_policy(policy, cfg.scenario, args.seeds, steps, out, sigma_deg=sigma,
                                  workers=args.workers, first_seed=args.first_seed, progress=not args.no_progress)
    if args.json:
        brief = {k: v for k, v in summary.items() if k != "per_seed"}
        brief["out"] = str(out)
        _emit_json(brief)
    else:
        s = summary
        print(f"evaluated {s['n_seeds']} seed(s) x {steps} steps (N = {cfg.scenario.N}) -> {out}")
        for key, label in (("polarization_aligned", "polarization at t=100"),
                           ("polarization_steady_mean", "polarization, steady window"),
                           ("elongation_steady", "elongation, steady-window median"),
                           ("elongation_peak", "elongation, peak before arrival"),
                           ("first_arrival", "first arrival (step)"), ("last_arrival", "last arrival (step)")):
            v = s[key]
            if v["n"]:
                print(f"  {label:36s} mean {v['mean']:9.3f}   min {v['min']:9.3f}   max {v['max']:9.3f}")
            else:
                print(f"  {label:36s} n/a")
        print(f"  {'success rate (all agents arrive)':36s} {s['success_rate']:.2f}")
        print(f"  files: {', '.join(s['files'].values())}")
    return 0


# -- rank ---------------------------------------------------------------------------------
def cmd_rank(args) -> int:
    from evaluation.evaluate import rank_policies, training_policies

    src = Path(args.train_dir)
    if not (src / "manifest.json").exists():
        raise PssimError(f"{src} is not a pssim training folder (no manifest.json)")
    paths = training_policies(src)
    if not paths:
        raise PssimError(f"{src} holds no snapshots or policies yet")
    cfg = load_preset(args.preset)
    cfg = apply_overrides(cfg, args)
    out = Path(args.out)
    prepare_output_dir(out, args.force)
    from evaluation.parallel import use_scheduler

    with use_scheduler(args.scheduler):
        res = rank_policies(paths, cfg.scenario, args.seeds, cfg.scenario.steps, out, workers=args.workers,
                            progress=not args.no_progress, base=src)
    if args.json:
        _emit_json({**res, "out": str(out)})
        return 0
    print(f"ranked {len(paths)} policies of {src} on {args.seeds} seed(s) x {cfg.scenario.steps} steps -> {out}")
    print(f"rule: {res['rule']}")
    print(f"{'rank':>4s}  {'policy':40s} {'success':>7s} {'pol100':>7s} {'elo_st':>7s} {'elo_pk':>7s} "
          f"{'entropy':>7s}  conflicts 2/6")
    for r in res["ranking"]:
        f = lambda v: "   n/a" if v is None else f"{v:7.3f}"  # noqa: E731
        print(f"{r['rank']:4d}  {r['policy']:40s} {r['success_rate']:7.2f} {f(r['polarization_aligned'])} "
              f"{f(r['elongation_steady'])} {f(r['elongation_peak'])} {r['entropy']:7.3f}  "
              f"{r['conflict_2']}/{r['conflict_6']}")
    return 0


# -- inspect ------------------------------------------------------------------------------
def cmd_inspect(args) -> int:
    from ..interpret import format_table, inspect_policy

    policy = _policy_arg(args.policy)
    info = inspect_policy(policy)
    heat = None
    if args.heatmap:
        heat = Path(args.heatmap)
        if heat.exists() and not args.force:
            raise OutputExistsError(f"{heat} exists; choose another path or use --force")
        try:
            from evaluation.figures import plot_heatmap
        except ImportError:
            raise PssimError("the heatmap needs matplotlib: pip install 'pssim[figures]'") from None
        try:
            plot_heatmap(policy, heat, title=f"ECM probability table: {info['provenance'].get('source', '')}")
        except OSError as exc:
            raise OutputExistsError(f"cannot write {heat}: {exc.strerror}") from None
        info["heatmap"] = str(heat)
    if args.json:
        _emit_json(info)
        return 0
    prov = policy.provenance
    print(f"policy: {prov.get('source')}")
    if prov.get("command"):
        print(f"  trained by: {prov.get('command')}  (run {prov.get('run')}, {prov.get('episodes')} episodes, "
              f"pssim {prov.get('pssim_version')})")
    print(f"  m = {policy.m} actions of {policy.dtheta_deg:g} deg (max turn {(policy.m - 1) / 2 * policy.dtheta_deg:g} deg), "
          f"k = {policy.k}, theta_th = {policy.theta_th_deg:g} deg")
    print()
    print(format_table(policy))
    print()
    print(f"average entropy   {info['average_entropy']:.3f}  (uniform: ln m = {info['max_entropy']:.3f})")
    print(f"average certainty {info['average_certainty']:.3f}")
    print(f"deterministic states (p >= 0.95): {len(info['deterministic_states'])} of 9 "
          f"{info['deterministic_states']}")
    print()
    print("decision rules (most likely action per state):")
    for r in info["rules"]:
        mark = "deterministic" if r["deterministic"] else f"p = {r['p']:.2f}"
        conflict = "  [conflict]" if r["conflict"] else ""
        print(f"  {r['state']} {r['name']:<38s} -> turn {r['turn_deg']:+6.1f} deg (action {r['action']:2d}), "
              f"{mark:>13s}, follows {r['follows']}{conflict}")
    print()
    for s, verdict in info["conflicts"].items():
        print(f"conflict state {s} ({info['rules'][int(s)]['name']}): follows the {verdict}"
              if verdict in ("target", "neighbours") else f"conflict state {s}: goes {verdict}")
    if heat:
        print(f"heatmap: {heat}")
    return 0


# -- bench --------------------------------------------------------------------------------
def cmd_bench(args) -> int:
    from ..bench import format_bench, run_bench

    if args.baseline and not Path(args.baseline).is_file():
        raise PssimError(f"--baseline {args.baseline}: no such kernels.py file")
    res = run_bench(quick=args.quick, baseline=args.baseline)
    if args.json:
        _emit_json(res)
    else:
        print(format_bench(res))
    return 0


def cmd_presets(args) -> int:
    from ..config import dumps_toml

    if args.name:
        cfg = load_preset(args.name)
        print(dumps_toml(cfg), end="")
    else:
        for name in preset_names():
            print(name)
    return 0


def register(sub) -> None:
    p = sub.add_parser("train", help="train independent PS runs in the point-agent world")
    p.add_argument("--preset", default="paper", help="preset name or TOML path (default: paper)")
    p.add_argument("--runs", type=_positive_int("--runs"), help="independent runs")
    p.add_argument("--episodes", type=_positive_int("--episodes"), help="episodes per run")
    p.add_argument("--seed", type=int, help="root seed")
    p.add_argument("--snapshots", type=int, nargs="*", help="episodes at which to save H")
    p.add_argument("--checkpoint-every", type=_positive_int("--checkpoint-every"), help="episodes between checkpoints")
    p.add_argument("--workers", type=_positive_int("--workers"), default=1, help="parallel processes")
    p.add_argument("--out", required=True, help="output folder")
    p.add_argument("--resume", action="store_true", help="continue the training in --out")
    p.add_argument("--force", action="store_true", help="replace an earlier training in --out")
    p.add_argument("--backend", choices=["kernel", "interface"], default="kernel",
                   help="fused numba kernel (fast) or the World-interface path (reference)")
    p.add_argument("--no-progress", action="store_true")
    p.add_argument("--json", action="store_true", help="print one JSON summary on stdout")
    add_scenario_overrides(p)
    add_scheduler_option(p)
    p.set_defaults(func=cmd_train)

    p = sub.add_parser("evaluate", help="evaluate a frozen policy over seeds in the point-agent world")
    p.add_argument("--policy", help="policy JSON (default: the shipped policy)")
    p.add_argument("--preset", default="paper")
    p.add_argument("--seeds", type=_positive_int("--seeds"), default=10)
    p.add_argument("--first-seed", type=int, default=0)
    p.add_argument("--workers", type=_positive_int("--workers"), default=1)
    p.add_argument("--out", required=True)
    p.add_argument("--force", action="store_true", help="write into a non-empty output folder")
    p.add_argument("--no-progress", action="store_true")
    p.add_argument("--json", action="store_true")
    add_scenario_overrides(p)
    add_scheduler_option(p)
    p.set_defaults(func=cmd_evaluate)

    p = sub.add_parser("rank", help="evaluate every snapshot of a training folder on the same seeds and rank them")
    p.add_argument("train_dir", help="a folder written by pssim train")
    p.add_argument("--preset", default="paper")
    p.add_argument("--seeds", type=_positive_int("--seeds"), default=3)
    p.add_argument("--workers", type=_positive_int("--workers"), default=1)
    p.add_argument("--out", required=True)
    p.add_argument("--force", action="store_true")
    p.add_argument("--no-progress", action="store_true")
    p.add_argument("--json", action="store_true")
    add_scenario_overrides(p)
    add_scheduler_option(p)
    p.set_defaults(func=cmd_rank)

    p = sub.add_parser("inspect", help="print the ECM table, entropy, certainty and decision rules of a policy")
    p.add_argument("policy", nargs="?", help="policy JSON (default: the shipped policy)")
    p.add_argument("--heatmap", help="write the probability table as a PNG heatmap here")
    p.add_argument("--force", action="store_true")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_inspect)

    p = sub.add_parser("bench", help="measure agent-steps per second of the kernels against a plain reference")
    p.add_argument("--quick", action="store_true", help="a short run (seconds)")
    p.add_argument("--baseline", metavar="KERNELS_PY",
                   help="another kernels.py (an older version, say) to time against this one in the same run")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_bench)

    p = sub.add_parser("presets", help="list presets, or print one")
    p.add_argument("name", nargs="?")
    p.set_defaults(func=cmd_presets)
