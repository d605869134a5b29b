"""Core subcommands: ``train``, ``evaluate``, ``inspect``, ``bench``, ``presets``."""

from __future__ import annotations

import argparse
import json
import shlex
import sys
from pathlib import Path
from typing import Any

from ..config import Config, ConfigError, load_preset, preset_names
from .common import (DEFAULT_FIRST_SEED, add_deprecated_alias, add_workers_option, emit_json,
                     positive_float, positive_int, seed_int)
from ..errors import PssimError
from ..policy import Policy, default_policy_path, load_policy


class OutputExistsError(PssimError):
    """An output file exists (and --force was not given) or cannot be written."""


def _command_line() -> str:
    return "pssim " + " ".join(shlex.quote(a) for a in sys.argv[1:])


def add_scheduler_option(p) -> None:
    p.add_argument("--scheduler", metavar="ADDRESS",
                   help="run on a dask.distributed cluster: 'local' or a scheduler address such as "
                        "tcp://host:8786 (needs pssim[cluster]; workers need pssim and a shared --out)")


#: (option, dest, section, key): the options that set one config field each
_AGENT_OPTIONS = (("--k", "k", "agent", "k"), ("--m", "m", "agent", "m"), ("--dtheta", "dtheta", "agent", "dtheta_deg"),
                  ("--theta-th", "theta_th", "agent", "theta_th_deg"), ("--eta", "eta", "agent", "eta"),
                  ("--gamma", "gamma", "agent", "gamma"), ("--w-d", "w_d", "agent", "w_d"),
                  ("--w-o", "w_o", "agent", "w_o"),
                  ("--reward-aggregation", "reward_aggregation", "agent", "reward_aggregation"),
                  ("--gamma-per", "gamma_per", "agent", "gamma_per"),
                  ("--distance-reward", "distance_reward", "agent", "distance_reward"),
                  ("--cosine-heading", "cosine_heading", "agent", "cosine_heading"),
                  ("--precision", "precision", "agent", "precision"))
_SCENARIO_OPTIONS = (("--sigma", "sigma", "agent", "sigma_deg"), ("--n", "n", "scenario", "N"),
                     ("--steps", "steps", "scenario", "steps"), ("--r0", "r0", "scenario", "R0"),
                     ("--target", "target", "scenario", "target"),
                     ("--target-velocity", "target_velocity", "scenario", "target_velocity"))
_TRAINING_OPTIONS = (("--runs", "runs", "training", "runs"), ("--episodes", "episodes", "training", "episodes"),
                     ("--seed", "seed", "training", "seed"), ("--snapshots", "snapshots", "training", "snapshots"),
                     ("--checkpoint-every", "checkpoint_every", "training", "checkpoint_every"))


def add_rollout_job_options(p) -> None:
    """Options of the commands that run frozen-policy rollouts into an output folder (evaluate, rank)."""
    add_workers_option(p)
    p.add_argument("--out", required=True, help="output folder (new or empty, unless --force)")
    p.add_argument("--force", action="store_true", help="write into a non-empty output folder")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--json", action="store_true", help="print one JSON summary on stdout")
    add_frozen_policy_options(p)
    add_scheduler_option(p)


def add_agent_options(p) -> None:
    g = p.add_argument_group("agent overrides")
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
    g.add_argument("--gamma-per", choices=["step", "episode"], help="damp H every step or once per episode")
    g.add_argument("--distance-reward", choices=["scaled", "sign"],
                   help="distance term: (d_prev - d_now) / (v dt) or its sign")
    g.add_argument("--cosine-heading", choices=["after", "before"],
                   help="orientation term: heading after this step's move, or the one perceived with")
    g.add_argument("--precision", choices=["float64", "float32"],
                   help="fast-path arithmetic: float64 (equal to the model) or float32 (docs/speed.md)")


def add_scenario_options(p) -> None:
    g = p.add_argument_group("scenario overrides")
    g.add_argument("--n", type=int, help="group size N")
    g.add_argument("--sigma", type=float, help="sensory noise, degrees")
    g.add_argument("--steps", type=int, help="steps per episode / rollout")
    g.add_argument("--target", type=float, nargs=2, metavar=("X", "Y"), help="target position")
    g.add_argument("--target-velocity", type=float, nargs=2, metavar=("VX", "VY"), help="target velocity")
    g.add_argument("--r0", type=float, help="start disc radius")


def add_scenario_overrides(p) -> None:
    """Every agent and scenario override (``pssim train``)."""
    add_agent_options(p)
    add_scenario_options(p)


class _NotApplicable(argparse.Action):
    """An agent option given to a command that runs a frozen policy: one line, exit 2."""

    def __call__(self, parser, namespace, values, option_string=None):
        parser.error(f"{option_string} does not apply to {parser.prog.split()[-1]}: the policy file fixes k, m, "
                     "dtheta and theta_th, and a frozen policy does not learn (eta, gamma, w_d, w_o, "
                     "reward aggregation); set the scenario with --n --steps --target --target-velocity --r0 --sigma")


def add_frozen_policy_options(p) -> None:
    """Scenario overrides for a frozen-policy command, and agent options refused with one line."""
    add_scenario_options(p)
    for opt in [o for o, *_ in _AGENT_OPTIONS] + ["--theta-max"]:
        p.add_argument(opt, action=_NotApplicable, nargs="?", help=argparse.SUPPRESS)


def _shown(val: Any) -> str:
    if isinstance(val, (list, tuple)):
        return " ".join(_shown(v) for v in val)
    return f"{val:g}" if isinstance(val, float) else str(val)


def given_overrides(args) -> list[tuple[str, str, str, Any]]:
    """``(label, section, key, value)`` for every config option on the command line, e.g. ``("--m 9", "agent", "m", 9)``."""
    out = []
    for opt, dest, sec, key in _AGENT_OPTIONS + _SCENARIO_OPTIONS + _TRAINING_OPTIONS:
        val = getattr(args, dest, None)
        if val is not None:
            out.append((f"{opt} {_shown(val)}", sec, key, list(val) if isinstance(val, (list, tuple)) else val))
    if getattr(args, "theta_max", None) is not None:
        m = getattr(args, "m", None)
        out.append((f"--theta-max {_shown(args.theta_max)}", "agent", "dtheta_deg", ("theta_max", args.theta_max, m)))
    return out


def _resolve(overrides, cfg: Config) -> list[tuple[str, str, str, Any]]:
    """--theta-max needs m: from --m, else from ``cfg``."""
    out = []
    for label, sec, key, val in overrides:
        if isinstance(val, tuple) and val and val[0] == "theta_max":
            m = val[2] if val[2] is not None else cfg.agent.m
            if m < 3:
                raise ConfigError("--theta-max needs m >= 3")
            val = val[1] / ((m - 1) / 2)
        out.append((label, sec, key, val))
    return out


def apply_overrides(cfg: Config, args) -> Config:
    sections: dict[str, dict[str, Any]] = {}
    for _, sec, key, val in _resolve(given_overrides(args), cfg):
        sections.setdefault(sec, {})[key] = val
    return cfg.replace(**sections)


# -- train --------------------------------------------------------------------------------
#: a conservative fused-kernel rate, agent-steps per second per worker (bench: 5-10 M on one core)
TRAIN_RATE = 4e6
#: trainings estimated to take longer than this (seconds) need --yes
TRAIN_CONFIRM_SECONDS = 600.0


def _duration(seconds: float) -> str:
    if seconds < 90:
        return f"{seconds:.0f} s"
    if seconds < 5400:
        return f"{seconds / 60:.0f} min"
    return f"{seconds / 3600:.1f} h"


def training_estimate(cfg: Config, workers: int) -> tuple[float, float]:
    """``(agent_steps, seconds)`` of a training at :data:`TRAIN_RATE` per worker (runs spread over workers)."""
    t, sc = cfg.training, cfg.scenario
    agent_steps = float(t.runs) * t.episodes * sc.steps * sc.N
    parallel = max(1, min(int(workers), t.runs))
    return agent_steps, agent_steps / (TRAIN_RATE * parallel)


def check_training_size(cfg: Config, args) -> None:
    """Refuse, with one line giving the scale and the estimate, a training over the threshold without --yes."""
    steps, secs = training_estimate(cfg, args.workers)
    if secs <= TRAIN_CONFIRM_SECONDS or args.yes:
        return
    t, sc = cfg.training, cfg.scenario
    preset = f"--preset {args.preset}" if args.preset else "the default preset paper"
    raise PssimError(f"this training ({preset}) is {t.runs} runs x {t.episodes} episodes x {sc.steps} steps x N = {sc.N} "
                     f"= {steps:.3g} agent-steps, estimated at {_duration(secs)} with {args.workers} worker(s) at "
                     f"~{TRAIN_RATE / 1e6:g} M agent-steps/s each; add --yes to start it, or try --preset quick "
                     f"(about {_duration(training_estimate(load_preset('quick'), args.workers)[1])})")


def cmd_train(args) -> int:
    from ..training import resume_config, train

    if args.resume:  # the folder's own config; options may only repeat it (or grow episodes and runs)
        from ..training import resume_base

        base = resume_base(Path(args.out), args.accept_config)
        given = _resolve(given_overrides(args), base)
        if args.preset is not None:
            preset = load_preset(args.preset)
            explicit = {(sec, key) for _, sec, key, _ in given}
            pdata = preset.to_dict()
            given = [(f"--preset {args.preset} ({sec}.{key} = {_shown(val)})", sec, key, val)
                     for sec in ("agent", "scenario", "training") for key, val in pdata[sec].items()
                     if (sec, key) not in explicit and not (sec == "training" and key in ("episodes", "runs"))] + given
        cfg = resume_config(args.out, given, accept_config=args.accept_config)
    else:
        cfg = apply_overrides(load_preset(args.preset or "paper"), args)
        check_training_size(cfg, args)
    world = init = None
    if args.world == "pybullet":
        cfg, world, init = _pybullet_training(args, cfg)
    elif args.init is not None:
        pol = load_policy(args.init)
        cfg = cfg.replace(agent={"k": pol.k, "m": pol.m, "dtheta_deg": pol.dtheta_deg, "theta_th_deg": pol.theta_th_deg})
        init = {"H": pol.H.tolist(), "source": str(args.init)}
    limits = None
    if getattr(args, "robot", None) is not None and world is None:
        if args.resume:
            raise PssimError("--robot: give it when a training starts; a resumed folder's config already holds "
                             "the limited turns")
        from robots.limits import limit_agent
        from robots.spec import load_robot

        cfg, limits = limit_agent(cfg, load_robot(args.robot), args.speed, args.dt)
    if args.accept_config and not args.resume:
        raise PssimError("--accept-config applies only with --resume (it accepts an edited config.toml)")
    summary = train(cfg, args.out, workers=args.workers, resume=args.resume, force=args.force,
                    backend="interface" if world is not None else args.backend, command=_command_line(),
                    progress=not args.no_progress, scheduler=args.scheduler, world=world, init=init,
                    accept_config=args.accept_config)
    png = _training_figure(Path(args.out))
    if png is not None:
        summary["training_png"] = png
    if limits is not None:
        summary["robot_limits"] = limits
        from ..fileio import atomic_write_text, json_default

        atomic_write_text(Path(args.out) / "robot_limits.json", json.dumps(limits, indent=1, default=json_default) + "\n")
    if args.json:
        emit_json(summary)
    else:
        print(f"trained {summary['runs']} run(s) x {summary['episodes']} episodes in {summary['wall_seconds']:.1f} s "
              f"-> {args.out}")
        if limits is not None:
            print(f"  robot limits: {limits['robot']} at {limits['speed_m_s']:g} m/s, {limits['period_s']:g} s per "
                  f"period turns at most {limits['feasible_turn_deg']:.3f} deg; dtheta "
                  f"{'scaled to' if limits['limited'] else 'kept at'} {limits['dtheta_deg']:.4f} deg "
                  f"(theta_max {limits['dtheta_deg'] * (cfg.agent.m - 1) / 2:.3f} deg)")
        for r in summary["per_run"]:
            print(f"  run {r['run']:3d}: entropy {r['entropy']:.3f}  certainty {r['certainty']:.3f}  "
                  f"deterministic rows {r['deterministic_rows']}  {Path(args.out) / r['policy']}")
    return 0


def _training_figure(out: Path) -> str | None:
    """``training.png`` (the learning curves of every run in ``out``) where matplotlib is
    installed: its path, else None."""
    try:
        from evaluation.figures import plot_training
    except ImportError:
        return None
    plot_training(sorted(out.glob("run_*/log.csv")), out / "training.png")
    return str(out / "training.png")


# -- evaluate -----------------------------------------------------------------------------
def policy_arg(path: str | None) -> Policy:
    pol = load_policy(path)
    pol.provenance.setdefault("source", str(path) if path else f"shipped default ({default_policy_path().name})")
    return pol


def _pybullet_training(args, cfg: Config) -> tuple[Config, dict[str, Any], dict[str, Any] | None]:
    """(config, world spec, initial H) for PS learning inside PyBullet (issue 11, item 6b).

    The scenario and ``[physics]`` come from the preset (default ``validate_epuck``; another
    robot gets :func:`robots.world.robot_scenario` at the preset's N and steps); the policy's
    k, m, dtheta and theta_th from ``--init``; the learning parameters from the preset's agent."""
    from robots.spec import load_robot
    from robots.world import robot_scenario

    if args.resume:
        raise PssimError("--world pybullet: resume is not supported yet; start a new folder with --init")
    preset = load_preset(args.preset or "validate_epuck")
    robot = args.robot or preset.robot.get("name") or "epuck"
    spec = load_robot(robot)
    paper = load_preset("paper")
    scen = preset.scenario if (args.preset or robot == "epuck") else robot_scenario(  # a robot the preset is not for
        spec, preset.scenario.N, steps=preset.scenario.steps)
    agent = paper.agent.to_dict()
    init = None
    if args.init is not None:
        pol = load_policy(args.init)
        agent.update(k=pol.k, m=pol.m, dtheta_deg=pol.dtheta_deg, theta_th_deg=pol.theta_th_deg)
        init = {"H": pol.H.tolist(), "source": str(args.init)}
    training = {"runs": args.runs or 1, "episodes": args.episodes or 3, "seed": 0 if args.seed is None else args.seed,
                "snapshots": [], "checkpoint_every": 1}
    out = apply_overrides(cfg.replace(agent=agent, scenario=scen.to_dict(), training=training), args)
    physics = preset.physics.to_dict() if len(preset.physics) else None
    world = {"factory": "robots.world:training_world", "kwargs": {"robot": robot, "physics": physics}}
    if out.agent.k >= out.scenario.N:
        raise PssimError(f"--world pybullet: k = {out.agent.k} neighbours needs more than {out.scenario.N} robots")
    return out, world, init


def add_controller_options(p) -> None:
    """``--controller module:Class`` and ``--controller-args JSON`` (docs/controllers.md)."""
    p.add_argument("--controller", metavar="MODULE:CLASS",
                   help="your own controller instead of a PS policy: an importable module or a .py file and a class "
                        "with m and decide(obs, act_rng, noise) -> (turns, states, actions) (docs/controllers.md; "
                        "example: examples/vicsek_controller.py:VicsekRule)")
    p.add_argument("--controller-args", metavar="JSON", help="keyword arguments of --controller as a JSON object")


def controller_arg(args):
    """The checked controller of ``--controller`` (None without it); refuses it beside ``--policy``."""
    if getattr(args, "controller", None) is None:
        if getattr(args, "controller_args", None):
            raise PssimError("--controller-args needs --controller")
        return None
    if getattr(args, "policy", None):
        raise PssimError("give --policy or --controller, not both")
    from evaluation.experiments.controllers import load_controller, parse_controller_args

    return load_controller(args.controller, parse_controller_args(args.controller_args))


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


def register(sub) -> None:
    p = sub.add_parser("train", help="train independent PS runs in the point-agent world")
    p.add_argument("--preset", help="preset name or TOML path (default: paper; with --resume: the folder's "
                                    "config.toml, and a given preset must agree with it)")
    p.add_argument("--runs", type=positive_int("--runs"), help="independent runs")
    p.add_argument("--episodes", type=positive_int("--episodes"), help="episodes per run")
    p.add_argument("--seed", type=seed_int("--seed"), help="root seed")
    p.add_argument("--snapshots", type=int, nargs="*", help="episodes at which to save H")
    p.add_argument("--checkpoint-every", type=positive_int("--checkpoint-every"), help="episodes between checkpoints")
    add_workers_option(p)
    p.add_argument("--out", required=True, help="output folder")
    p.add_argument("--resume", action="store_true",
                   help="continue the training in --out with its own config (options may only repeat it; "
                        "--episodes and --runs may grow)")
    p.add_argument("--accept-config", action="store_true",
                   help="with --resume: train on with an edited config.toml (the edit is recorded in the manifest)")
    p.add_argument("--force", action="store_true", help="replace an earlier training in --out")
    p.add_argument("--backend", choices=["kernel", "interface"], default="kernel",
                   help="fused numba kernel (fast, the default) or the World-interface path (reference)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--json", action="store_true", help="print one JSON summary on stdout")
    p.add_argument("--yes", action="store_true",
                   help=f"start a training estimated to take over {TRAIN_CONFIRM_SECONDS / 60:g} min (at "
                        f"~{TRAIN_RATE / 1e6:g} M agent-steps/s per worker); without it such a training is refused "
                        "with its scale and estimate")
    p.add_argument("--world", choices=["point", "pybullet"], default="point",
                   help="where PS learns: the point-agent world (default) or robots in PyBullet (with --robot and "
                        "--init: continued learning from a given policy; scenario and physics from the preset, "
                        "default validate_epuck)")
    p.add_argument("--init", metavar="POLICY", help="start every run from this policy's H instead of all ones")
    p.add_argument("--robot", metavar="NAME_OR_URDF",
                   help="train within this robot's limits: dtheta scaled so the largest turn is the robot's largest "
                        "feasible turn per control period at --speed (robots.limits)")
    p.add_argument("--speed", dest="speed", type=positive_float("--speed"), default=0.1,
                   help="with --robot: the robot's forward speed, m/s, as validate's --speed (default 0.1)")
    p.add_argument("--dt", dest="dt", type=positive_float("--dt"), default=0.1,
                   help="with --robot: the robot's control period, s, as validate's --dt (default 0.1)")
    add_deprecated_alias(p, "--robot-speed", "--speed", "speed", type=positive_float("--robot-speed"))
    add_deprecated_alias(p, "--robot-period", "--dt", "dt", type=positive_float("--robot-period"))
    add_scenario_overrides(p)
    add_scheduler_option(p)
    p.set_defaults(func=cmd_train)

    p = sub.add_parser("evaluate", help="evaluate a frozen policy over seeds in the point-agent world")
    p.add_argument("--policy", help="policy JSON (default: the shipped policy)")
    p.add_argument("--preset", default="paper", help="scenario: preset name or TOML path (default paper)")
    p.add_argument("--seeds", type=positive_int("--seeds"), default=10, help="rollout seeds (default 10)")
    p.add_argument("--first-seed", type=seed_int("--first-seed"), default=DEFAULT_FIRST_SEED,
                   help=f"first rollout seed, as in pssim experiment (default {DEFAULT_FIRST_SEED})")
    add_rollout_job_options(p)
    add_controller_options(p)
    p.set_defaults(func=cmd_evaluate)

    p = sub.add_parser("rank", help="evaluate every snapshot of a training folder on the same seeds and rank them")
    p.add_argument("train_dir", help="a folder written by pssim train")
    p.add_argument("--preset", default="paper", help="scenario: preset name or TOML path (default paper)")
    p.add_argument("--seeds", type=positive_int("--seeds"), default=3, help="rollout seeds per policy (default 3)")
    add_rollout_job_options(p)
    p.set_defaults(func=cmd_rank)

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

    p = sub.add_parser("bench", help="measure agent-steps per second of the fast path against the reference model")
    p.add_argument("--quick", action="store_true", help="a short run (seconds)")
    p.add_argument("--baseline", metavar="TREE",
                   help="root of another pssim checkout (an older commit's git worktree, say) to time against this one in the same run")
    p.add_argument("--large", action="store_true",
                   help="also swarms of 10^4 to 10^6 agents, frozen H, grid index (with --quick: up to 10^5)")
    p.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    p.set_defaults(func=cmd_bench)

    p = sub.add_parser("presets", help="list the shipped presets with their descriptions, or print one as TOML",
                       description="Without NAME: each shipped preset's name and description. With NAME (a preset "
                                   "name or a .toml path): its resolved config as TOML.")
    p.add_argument("name", nargs="?", metavar="NAME", help="a preset name or .toml path to print (default: list them all)")
    p.add_argument("--json", action="store_true",
                   help="print JSON: {presets: [{name, description, path, sections}]}, or with NAME that object "
                        "and its resolved config")
    p.set_defaults(func=cmd_presets)
