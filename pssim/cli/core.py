"""Core subcommands: ``evaluate``, ``rank``, ``inspect``, ``bench``, ``presets`` (``train``: :mod:`.train`;
the shared options: :mod:`.options`)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from ..config import Config, load_preset, preset_names
from .common import DEFAULT_FIRST_SEED, emit_json, positive_int, seed_int
from ..errors import PssimError
from ..policy import Policy
from .options import (OutputExistsError, add_controller_options, add_rollout_job_options, apply_overrides,
                      controller_arg, policy_arg)


def _evaluate_controller(ctrl, cfg: Config, args) -> int:
    """``pssim evaluate --controller``: the frozen sweep of one case (per_seed.csv, table.csv,
    summary.json, report.html), in the plain point-agent world of the preset's scenario."""
    from evaluation.experiments.sweep import Case, METRICS, frozen_sweep

    nominal = Config()
    extra = [sec for sec in ("perception", "arena", "actuation", "faults") if getattr(cfg, sec) != getattr(nominal, sec)]
    if extra:
        raise PssimError(f"--controller runs in the plain point-agent world; the preset's [{extra[0]}] is not "
                         "applied to it (use a preset without it)")
    if ctrl.k >= cfg.scenario.N:
        raise PssimError(f"the controller looks at k = {ctrl.k} neighbours: N must be larger than {ctrl.k}")
    case = Case({"controller": ctrl.name}, ctrl, cfg.scenario, cfg.agent.sigma_deg, label=ctrl.name)
    s = frozen_sweep("evaluate", args.out, [case], seeds=args.seeds, first_seed=args.first_seed,
                     steps=cfg.scenario.steps, workers=args.workers, scheduler=args.scheduler,
                     progress=not args.no_progress, force=args.force, figures=True, x_key=None, x_label="",
                     summary={"controller": ctrl.describe()})
    if args.json:
        emit_json({**s, "out": str(args.out)})
        return 0
    row = s["table"][0]
    print(f"evaluated controller {ctrl.name} on {row['n']} seed(s) x {cfg.scenario.steps} steps "
          f"(N = {cfg.scenario.N}) -> {args.out}")
    for key in METRICS[:10]:
        v = row.get(key)
        if v is not None:
            print(f"  {key:28s} median {v:9.3f}  [{row[key + '_lo']:.3f}, {row[key + '_hi']:.3f}]")
    print(f"  files: {', '.join(s['files'].values())}")
    return 0


def cmd_evaluate(args) -> int:
    from evaluation.evaluate import evaluate_policy

    ctrl = controller_arg(args)
    cfg = apply_overrides(load_preset(args.preset), args)
    if ctrl is not None:
        return _evaluate_controller(ctrl, cfg, args)
    policy = policy_arg(args.policy)
    out = Path(args.out)
    summary = evaluate_policy(policy, cfg.scenario, args.seeds, cfg.scenario.steps, out,
                              sigma_deg=cfg.agent.sigma_deg, workers=args.workers, first_seed=args.first_seed,
                              progress=not args.no_progress, scheduler=args.scheduler, force=args.force,
                              perception=cfg.perception, arena=cfg.arena, actuation=cfg.actuation,
                              faults=cfg.faults)
    if args.json:
        brief = {k: v for k, v in summary.items() if k != "per_seed"}
        brief["out"] = str(out)
        emit_json(brief)
    else:
        s = summary
        print(f"evaluated {s['n_seeds']} seed(s) x {s['steps']} steps (N = {cfg.scenario.N}) -> {out}")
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
    from evaluation.evaluate import rank_training

    cfg = apply_overrides(load_preset(args.preset), args)
    out = Path(args.out)
    res = rank_training(args.train_dir, cfg.scenario, args.seeds, cfg.scenario.steps, out,
                        sigma_deg=cfg.agent.sigma_deg, workers=args.workers, progress=not args.no_progress,
                        scheduler=args.scheduler, force=args.force)
    if args.json:
        emit_json({**res, "out": str(out)})
        return 0
    print(f"ranked {len(res['ranking'])} policies of {args.train_dir} on {args.seeds} seed(s) x {res['steps']} steps "
          f"-> {out}")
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

    policy = policy_arg(args.policy)
    if not args.diagnostics:
        given = [opt for opt, val in (("--seeds", args.seeds), ("--steps", args.steps), ("--preset", args.preset),
                                      ("--sample", args.sample)) if val is not None]
        if given:
            raise PssimError(f"{given[0]} sets the rollouts of --diagnostics; add --diagnostics")
    elif args.diff:
        raise PssimError("--diagnostics reads one policy; run it without --diff")
    if args.diff:
        from ..interpret import format_diff, policy_diff

        d = policy_diff(policy, policy_arg(args.diff))
        if args.json:
            emit_json(d)
        else:
            print(format_diff(d))
        return 0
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
    if args.diagnostics:
        info["diagnostics"] = _inspect_diagnostics(policy, args)
    if args.json:
        emit_json(info)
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
    if args.diagnostics:
        from ..diagnostics import format_diagnostics

        print()
        print(format_diagnostics(info["diagnostics"]))
    return 0


def _inspect_diagnostics(policy: Policy, args) -> dict[str, Any]:
    """:func:`pssim.diagnostics.visit_diagnostics` of ``policy`` in the ``--preset`` scenario (default
    paper) with the preset's reward readings and the policy's k, m, dtheta and theta_th."""
    from ..diagnostics import DEFAULT_SAMPLE, visit_diagnostics

    preset = args.preset or "paper"
    cfg = load_preset(preset).replace(agent={"k": policy.k, "m": policy.m, "dtheta_deg": policy.dtheta_deg,
                                             "theta_th_deg": policy.theta_th_deg})
    if policy.k >= cfg.scenario.N:
        raise PssimError(f"--diagnostics: the policy's k = {policy.k} needs more than the {cfg.scenario.N} agents "
                         f"of --preset {preset}")
    d = visit_diagnostics(policy, cfg.scenario, cfg.agent, range(args.seeds or 2), args.steps,
                          sample=args.sample or DEFAULT_SAMPLE)
    d["preset"] = preset
    return d


# -- bench --------------------------------------------------------------------------------
def cmd_bench(args) -> int:
    from ..bench import format_bench, run_bench

    if args.baseline and not (Path(args.baseline) / "pssim" / "__init__.py").is_file():
        raise PssimError(f"--baseline {args.baseline}: not the root of a pssim source tree (no pssim/__init__.py)")
    res = run_bench(quick=args.quick, baseline=args.baseline, large=True if args.large else None)
    if args.json:
        emit_json(res)
    else:
        print(format_bench(res))
    return 0


def cmd_presets(args) -> int:
    from ..config import dumps_toml, preset_info

    if args.name:
        cfg = load_preset(args.name)
        if args.json:
            emit_json({**preset_info(args.name), "config": cfg.to_dict()})
        else:
            print(dumps_toml(cfg), end="")
        return 0
    infos = [preset_info(name) for name in preset_names()]
    if args.json:
        emit_json({"presets": infos})
    else:
        width = max(len(i["name"]) for i in infos)
        for i in infos:
            print(f"{i['name']:<{width}s}  {i['description']}")
    return 0


def _register_evaluate(sub) -> None:
    p = sub.add_parser("evaluate", help="evaluate a frozen policy over seeds in the point-agent world")
    p.add_argument("--policy", help="policy JSON (default: the shipped policy)")
    p.add_argument("--preset", default="paper", help="scenario: preset name or TOML path (default paper)")
    p.add_argument("--seeds", type=positive_int("--seeds"), default=10, help="rollout seeds (default 10)")
    p.add_argument("--first-seed", type=seed_int("--first-seed"), default=DEFAULT_FIRST_SEED,
                   help=f"first rollout seed, as in pssim experiment (default {DEFAULT_FIRST_SEED})")
    add_rollout_job_options(p)
    add_controller_options(p)
    p.set_defaults(func=cmd_evaluate)


def _register_rank(sub) -> None:
    p = sub.add_parser("rank", help="evaluate every snapshot of a training folder on the same seeds and rank them")
    p.add_argument("train_dir", help="a folder written by pssim train")
    p.add_argument("--preset", default="paper", help="scenario: preset name or TOML path (default paper)")
    p.add_argument("--seeds", type=positive_int("--seeds"), default=3, help="rollout seeds per policy (default 3)")
    add_rollout_job_options(p)
    p.set_defaults(func=cmd_rank)


def _register_inspect(sub) -> None:
    p = sub.add_parser("inspect", help="print the ECM table, entropy, certainty and decision rules of a policy")
    p.add_argument("policy", nargs="?", help="policy JSON (default: the shipped policy)")
    p.add_argument("--diff", metavar="POLICY", help="compare with this policy state by state (turns in degrees)")
    p.add_argument("--heatmap", help="write the probability table as a PNG heatmap here")
    p.add_argument("--force", action="store_true", help="overwrite an existing --heatmap file")
    p.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    p.add_argument("--diagnostics", action="store_true",
                   help="learning diagnostics from frozen rollouts: per-state visits before / after the agent's own "
                        "arrival, the mean |target angle| there, and the reward spread between actions (the one-step "
                        "reward every action would have earned at sampled visits)")
    p.add_argument("--seeds", type=positive_int("--seeds"), help="--diagnostics: rollout seeds 0..N-1 (default 2)")
    p.add_argument("--steps", type=positive_int("--steps"),
                   help="--diagnostics: steps per rollout (default: the preset's, 10,000 for paper)")
    p.add_argument("--preset", help="--diagnostics: scenario and reward readings, a preset name or TOML path "
                                    "(default paper; k, m, dtheta and theta_th are the policy's)")
    p.add_argument("--sample", type=positive_int("--sample"),
                   help="--diagnostics: visits per state, phase and seed for the reward spread (default 1000)")
    p.set_defaults(func=cmd_inspect)


def _register_bench(sub) -> None:
    p = sub.add_parser("bench", help="measure agent-steps per second of the fast path against the reference model")
    p.add_argument("--quick", action="store_true", help="a short run (seconds)")
    p.add_argument("--baseline", metavar="TREE",
                   help="root of another pssim checkout (an older commit's git worktree, say) to time against this one in the same run")
    p.add_argument("--large", action="store_true",
                   help="also swarms of 10^4 to 10^6 agents, frozen H, grid index (with --quick: up to 10^5)")
    p.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    p.set_defaults(func=cmd_bench)


def _register_presets(sub) -> None:
    p = sub.add_parser("presets", help="list the shipped presets with their descriptions, or print one as TOML",
                       description="Without NAME: each shipped preset's name and description. With NAME (a preset "
                                   "name or a .toml path): its resolved config as TOML.")
    p.add_argument("name", nargs="?", metavar="NAME", help="a preset name or .toml path to print (default: list them all)")
    p.add_argument("--json", action="store_true",
                   help="print JSON: {presets: [{name, description, path, sections}]}, or with NAME that object "
                        "and its resolved config")
    p.set_defaults(func=cmd_presets)


def register(sub) -> None:
    """Add ``evaluate``, ``rank``, ``inspect``, ``bench`` and ``presets`` to the pssim command line."""
    _register_evaluate(sub)
    _register_rank(sub)
    _register_inspect(sub)
    _register_bench(sub)
    _register_presets(sub)
