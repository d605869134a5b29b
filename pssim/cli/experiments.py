"""``pssim experiment NAME``: the paper's experiments and baselines (evaluation/experiments/).

    pssim experiment granularity --m 3 5 9 15 25 35 --runs 2 --episodes 100 --out DIR
    pssim experiment weights --pairs 1:0 0.5:0.5 0:1 --out DIR
    pssim experiment noise --sigmas 0 5 10 20 30 [--policy P] --out DIR
    pssim experiment targets [--moving-velocity 0.2 -0.2] --out DIR
    pssim experiment scale --sizes 50 100 200 --out DIR
    pssim experiment vicsek --w 0 0.25 0.5 1 [--noise-width 10] [--clip-turn 35] [--no-ps] --out DIR
    pssim experiment dqn --episodes 20 --train-steps 1000 --out DIR
    pssim experiment queue --seeds 10 --steps 10000 [--policy P] [--w 0 0.5 1] --out DIR

Every experiment writes per_seed.csv, table.csv (median and 95% interval over seeds),
summary.json and PNG figures into --out, which must be empty or new unless --force.
``--json`` prints the summary on stdout. Scales are small by default; the options reach
the paper's. This module only parses, calls evaluation.experiments and prints.
"""

from __future__ import annotations

import argparse
from typing import Any
from pathlib import Path

from .common import DEFAULT_FIRST_SEED, checked_number, add_workers_option, emit_json, seed_int, nonneg_float, positive_int
from ..config import ConfigError, load_preset
from ..errors import PssimError


def _parse_pair(text: str) -> tuple[float, float]:
    try:
        a, b = text.split(":")
        return float(a), float(b)
    except ValueError:
        raise ConfigError(f"--pairs takes W_D:W_O pairs such as 0.5:0.5, got {text!r}") from None


def _emit(summary: dict[str, Any], args) -> None:
    from evaluation.experiments import format_summary

    if args.json:
        brief = {k: v for k, v in summary.items() if k not in ("per_seed", "base_config")}
        brief["out"] = str(args.out)
        emit_json(brief)
    else:
        print(format_summary(summary, str(args.out)))


def _settings(args) -> dict[str, Any]:
    """The preset, and ``run`` (and for the training experiments ``train``) settings from the options."""
    from evaluation.experiments import RunSettings, TrainSettings

    kw: dict[str, Any] = {"cfg": load_preset(args.preset),
                          "run": RunSettings(seeds=args.seeds, first_seed=args.first_seed, steps=args.steps,
                                             N=getattr(args, "n", None), workers=args.workers,
                                             scheduler=args.scheduler, progress=not args.no_progress,
                                             force=args.force)}
    if args.experiment in ("granularity", "weights", "dqn"):
        kw["train"] = TrainSettings(runs=args.runs, episodes=args.episodes, train_steps=args.train_steps,
                                    train_n=args.train_n, train_seed=args.train_seed, backend=args.backend)
    return kw


def _policy_kw(args) -> dict[str, Any]:
    """``--policy``: one policy file (or the shipped one), or a folder of policy files (a set: every
    run's policy evaluated, the figures pooled over runs and seeds)."""
    from .options import policy_arg

    if args.policy and Path(args.policy).is_dir():
        return {"policy": args.policy}
    return {"policy": policy_arg(args.policy)}


def cmd_experiment(args) -> int:
    name = args.experiment
    pairs = [_parse_pair(p) for p in args.pairs] if name == "weights" else None  # before any kernel compiles
    from evaluation import experiments as E

    kw = _settings(args)
    if name == "granularity":
        res = E.granularity_sweep(args.out, args.m, args.theta_max, **kw)
    elif name == "weights":
        res = E.reward_weight_sweep(args.out, pairs, **kw)
    elif name == "noise":
        res = E.noise_robustness(args.out, args.sigmas, **kw, **_policy_kw(args))
    elif name == "targets":
        res = E.target_generalization(args.out, moving_velocity=tuple(args.moving_velocity), distance=args.distance,
                                      moving_speeds=args.moving_speeds, **kw, **_policy_kw(args))
    elif name == "scale":
        res = E.group_size_scaling(args.out, args.sizes, scale_radius=args.scale_radius, **kw, **_policy_kw(args))
    elif name == "vicsek":
        pol = {} if args.no_ps else _policy_kw(args)
        res = E.vicsek_comparison(args.out, args.w, include_ps=not args.no_ps, noise_width_deg=args.noise_width,
                                  theta_max_deg=args.clip_turn, form=args.form, sigma_deg=args.sigma, **kw, **pol)
    elif name == "queue":
        res = E.queue_comparison(args.out, args.w, seeker_theta_max_deg=args.seeker_theta_max,
                                 noise_width_deg=args.noise_width, theta_max_deg=args.clip_turn, **kw,
                                 **_policy_kw(args))
    elif name == "dqn":
        pol = _policy_kw(args) if args.policy else {}
        opts = {k: v for k, v in (("lr", args.lr), ("discount", args.discount), ("target_sync", args.target_sync),
                                  ("batch_size", args.batch_size)) if v is not None}
        res = E.dqn_comparison(args.out, dqn_options=opts, mode=args.mode, train_ps=not args.no_ps_train, **kw,
                               **pol)
    else:  # pragma: no cover - argparse restricts the names
        raise PssimError(f"unknown experiment {name!r}")
    _emit(res, args)
    return 0


def _parents() -> dict[str, argparse.ArgumentParser]:
    """The option groups the experiments share: evaluation and output, --n, --policy, training scale."""
    common = argparse.ArgumentParser(add_help=False)
    g = common.add_argument_group("evaluation and output")
    g.add_argument("--out", required=True, help="output folder (new or empty, unless --force)")
    g.add_argument("--force", action="store_true", help="write into a non-empty output folder")
    g.add_argument("--preset", default="paper", help="base config: preset name or TOML path (default: paper)")
    g.add_argument("--seeds", type=positive_int("--seeds"), default=3, help="evaluation seeds per setting (default 3)")
    g.add_argument("--first-seed", type=seed_int("--first-seed"), default=DEFAULT_FIRST_SEED,
                   help=f"first evaluation seed, as in pssim evaluate (default {DEFAULT_FIRST_SEED})")
    g.add_argument("--steps", type=positive_int("--steps"), default=6000, help="evaluation steps (default 6000)")
    add_workers_option(g)
    g.add_argument("--scheduler", metavar="ADDRESS",
                   help="run the rollouts on a dask.distributed cluster: 'local' or tcp://host:8786 (pssim[cluster])")
    g.add_argument("--no-progress", action="store_true", help="no progress bar")
    g.add_argument("--json", action="store_true", help="print the summary as JSON on stdout")

    with_n = argparse.ArgumentParser(add_help=False)
    with_n.add_argument("--n", type=positive_int("--n"), help="evaluation group size N (default: the preset's)")

    pol = argparse.ArgumentParser(add_help=False)
    pol.add_argument("--policy", help="PS policy JSON, or a folder of them to evaluate every one (for example a "
                                      "protocol's policies/; default: the shipped policy)")

    tr = argparse.ArgumentParser(add_help=False)
    t = tr.add_argument_group("training scale (small by default; the paper: 30 runs x 5000 episodes x 10000 steps)")
    t.add_argument("--runs", type=positive_int("--runs"), default=2, help="independent training runs per setting (default 2)")
    t.add_argument("--episodes", type=positive_int("--episodes"), default=100, help="training episodes per run (default 100)")
    t.add_argument("--train-steps", type=positive_int("--train-steps"), default=2000, help="steps per training episode (default 2000)")
    t.add_argument("--train-n", type=positive_int("--train-n"), help="training group size (default: the preset's)")
    t.add_argument("--train-seed", type=int, default=0, help="root seed of the training (default 0)")
    t.add_argument("--backend", choices=["kernel", "interface"], default="kernel",
                   help="fused numba kernel (fast, the default) or the World-interface path (reference)")
    return {"common": common, "with_n": with_n, "pol": pol, "tr": tr}


def _add_training(esub, P: dict[str, argparse.ArgumentParser]) -> None:
    """granularity and weights: train PS at each setting, then evaluate."""
    e = esub.add_parser("granularity", parents=[P["common"], P["with_n"], P["tr"]],
                        help="Table 3: train and evaluate over m")
    e.add_argument("--m", type=int, nargs="+", default=[3, 5, 9, 15, 25, 35], help="action counts (odd, >= 3; default 3 5 9 15 25 35)")
    e.add_argument("--theta-max", type=float, default=35.0, help="fixed largest turn theta_max_deg, degrees (default 35)")

    e = esub.add_parser("weights", parents=[P["common"], P["with_n"], P["tr"]],
                        help="Table 4: train and evaluate over (w_d, w_o)")
    e.add_argument("--pairs", nargs="+", default=["1:0", "0.9:0.1", "0.7:0.3", "0.5:0.5", "0.3:0.7", "0:1"],
                   help="W_D:W_O pairs (default 1:0 0.9:0.1 0.7:0.3 0.5:0.5 0.3:0.7 0:1)")


def _add_frozen(esub, P: dict[str, argparse.ArgumentParser]) -> None:
    """noise, targets, scale and vicsek: frozen controllers over one swept setting."""
    frozen = [P["common"], P["with_n"], P["pol"]]
    e = esub.add_parser("noise", parents=frozen, help="Fig 18: frozen policy under sensory noise")
    e.add_argument("--sigmas", type=nonneg_float("--sigmas"), nargs="+", default=[0, 5, 10, 20, 30],
                   help="noise standard deviations, degrees (default 0 5 10 20 30)")

    e = esub.add_parser("targets", parents=frozen, help="Figs 20-22: rotated and moving targets")
    e.add_argument("--moving-velocity", type=float, nargs=2, default=[0.2, -0.2], metavar=("VX", "VY"),
                   help="velocity of the moving target, per step (default 0.2 -0.2)")
    e.add_argument("--distance", type=float, default=4243.0, help="target distance from the origin (default 4243)")
    e.add_argument("--moving-speeds", type=nonneg_float("--moving-speeds"), nargs="+", metavar="S",
                   help="sweep the moving target's lost speed: one case per speed (per step, below v), along the "
                        "direction of --moving-velocity")

    e = esub.add_parser("scale", parents=[P["common"], P["pol"]], help="Fig 23: frozen policy at larger N")
    e.add_argument("--sizes", type=positive_int("--sizes"), nargs="+", default=[50, 100, 200],
                   help="group sizes N (default 50 100 200)")
    e.add_argument("--scale-radius", action="store_true", help="grow the start radius as sqrt(N / 50)")

    e = esub.add_parser("vicsek", parents=frozen, help="Figs 12-13: weighted Vicsek over w vs PS")
    e.add_argument("--w", type=float, nargs="+", default=[0.0, 0.1, 0.25, 0.5, 0.75, 1.0], help="target weights (default 0 0.1 0.25 0.5 0.75 1)")
    e.add_argument("--noise-width", type=nonneg_float("--noise-width"), default=10.0, help="Vicsek uniform direction-noise width eta_v, degrees (default 10)")
    e.add_argument("--clip-turn", type=float, help="clip the Vicsek turn to +- this many degrees (default: unbounded)")
    e.add_argument("--form", choices=["convex", "additive"], default="convex",
                   help="convex: (1-w) n + w t (default); additive: n + w t")
    e.add_argument("--sigma", type=nonneg_float("--sigma"), default=0.0, help="sensory noise, degrees (default 0)")
    e.add_argument("--no-ps", action="store_true", help="Vicsek only (no PS policy needed)")


def _add_dqn(esub, P: dict[str, argparse.ArgumentParser]) -> None:
    """dqn: the DQN baseline against PS with the same budget (its own training options)."""
    e = esub.add_parser("dqn", parents=[P["common"], P["with_n"], P["pol"]], help="Table 2 / Fig 14: DQN vs PS")
    e.add_argument("--episodes", type=positive_int("--episodes"), default=20, help="training episodes (DQN and PS; default 20)")
    e.add_argument("--train-steps", type=positive_int("--train-steps"), default=1000,
                   help="steps per training episode (default 1000)")
    e.add_argument("--train-n", type=positive_int("--train-n"), help="training group size (default: the preset's)")
    e.add_argument("--train-seed", type=int, default=0, help="root seed of the training (default 0)")
    e.add_argument("--backend", choices=["kernel", "interface"], default="kernel",
                   help="PS training: fused numba kernel (fast, the default) or the World-interface path")
    e.add_argument("--runs", type=positive_int("--runs"), default=1,
                   help="independent DQN runs, and as many PS runs with the same budget (default 1)")
    e.add_argument("--lr", type=float, help="DQN learning rate (default 0.001)")
    e.add_argument("--discount", type=float, help="DQN discount factor, in [0, 1) (default 0.9)")
    e.add_argument("--target-sync", type=positive_int("--target-sync"),
                   help="DQN updates between target-network copies (default 500)")
    e.add_argument("--batch-size", type=positive_int("--batch-size"), help="DQN minibatch size (default 64)")
    e.add_argument("--mode", choices=["greedy", "softmax"], default="greedy",
                   help="DQN action choice when evaluated: greedy (default) or softmax")
    e.add_argument("--no-ps-train", action="store_true", help="skip PS training with the same budget")


def _add_queue(esub, P: dict[str, argparse.ArgumentParser]) -> None:
    """queue: PS, a target seeker and Vicsek over w on the same seeds."""
    e = esub.add_parser("queue", parents=[P["common"], P["with_n"], P["pol"]],
                        help="queue or convergence: PS, a target seeker and Vicsek over w on the same seeds "
                             "(elongation, longitudinal order, circling)")
    # ranges checked by argparse, before the experiments' import compiles a kernel (one line on bad input)
    e.add_argument("--w", type=checked_number("--w", float, lambda v: 0 <= v <= 1, "in [0, 1]", "a number"), nargs="+",
                   default=[0.0, 0.1, 0.25, 0.5, 0.75, 1.0],
                   help="Vicsek target weights, each in [0, 1] (default 0 0.1 0.25 0.5 0.75 1)")
    e.add_argument("--seeker-theta-max", default=35.0,
                   type=checked_number("--seeker-theta-max", float, lambda v: 0 < v <= 180, "in (0, 180]", "a number"),
                   help="the target seeker's largest turn per step, degrees, in (0, 180] (default 35)")
    e.add_argument("--noise-width", type=nonneg_float("--noise-width"), default=10.0,
                   help="Vicsek uniform direction-noise width eta_v, degrees (default 10)")
    e.add_argument("--clip-turn", type=float, help="clip the Vicsek turn to +- this many degrees (default: unbounded)")


def register(sub) -> None:
    p = sub.add_parser("experiment", help="run one of the paper's experiments (granularity, weights, noise, "
                                          "targets, scale, vicsek, dqn, queue)")
    esub = p.add_subparsers(dest="experiment", metavar="NAME", parser_class=type(p))
    esub.required = True
    parents = _parents()
    for add in (_add_training, _add_frozen, _add_dqn, _add_queue):  # the order of pssim experiment --help
        add(esub, parents)
    for name in ("granularity", "weights", "noise", "targets", "scale", "vicsek", "dqn", "queue"):
        esub.choices[name].set_defaults(func=cmd_experiment)


__all__ = ["register"]
