"""``pssim train``: independent PS runs in the point-agent world (or continued on robots), with
the size check, resume and the training figure."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from ..config import Config, load_preset
from .common import add_deprecated_alias, add_workers_option, emit_json, positive_float, positive_int, seed_int
from ..errors import PssimError
from ..policy import load_policy
from .options import (add_scenario_overrides, add_scheduler_option, apply_overrides, command_line,
                      given_overrides, resolve_overrides, shown_value)


# -- train --------------------------------------------------------------------------------
#: a conservative fused-kernel rate, agent-steps per second per worker (bench: 5-10 M on one core)
TRAIN_RATE = 4e6
#: agent-steps per second of one worker training with the avoidance layer (the twin through the
#: World interface; measured at N = 20 and 50 on the 2-core machine, docs/physics.md section 19)
SAFE_TRAIN_RATE = 2e4


#: trainings estimated to take longer than this (seconds) need --yes
TRAIN_CONFIRM_SECONDS = 600.0


def _duration(seconds: float) -> str:
    if seconds < 90:
        return f"{seconds:.0f} s"
    if seconds < 5400:
        return f"{seconds / 60:.0f} min"
    return f"{seconds / 3600:.1f} h"


def training_rate(cfg: Config) -> float:
    """Agent-steps/s of one worker training ``cfg``: :data:`SAFE_TRAIN_RATE` with the avoidance
    layer (the twin through the World interface), else :data:`TRAIN_RATE`."""
    return SAFE_TRAIN_RATE if cfg.safety.enabled else TRAIN_RATE


def training_estimate(cfg: Config, workers: int) -> tuple[float, float]:
    """``(agent_steps, seconds)`` of a training at :func:`training_rate` per worker (runs spread
    over workers)."""
    t, sc = cfg.training, cfg.scenario
    agent_steps = float(t.runs) * t.episodes * sc.steps * sc.N
    parallel = max(1, min(int(workers), t.runs))
    return agent_steps, agent_steps / (training_rate(cfg) * parallel)


def check_training_size(cfg: Config, args) -> None:
    """Refuse, with one line giving the scale and the estimate, a training over the threshold without --yes."""
    steps, secs = training_estimate(cfg, args.workers)
    if secs <= TRAIN_CONFIRM_SECONDS or args.yes:
        return
    t, sc = cfg.training, cfg.scenario
    rate = training_rate(cfg)
    preset = f"--preset {args.preset}" if args.preset else "the default preset paper"
    raise PssimError(f"this training ({preset}) is {t.runs} runs x {t.episodes} episodes x {sc.steps} steps x N = {sc.N} "
                     f"= {steps:.3g} agent-steps, estimated at {_duration(secs)} with {args.workers} worker(s) at "
                     f"~{rate / 1e6:g} M agent-steps/s each; add --yes to start it, or try --preset quick "
                     f"(about {_duration(training_estimate(load_preset('quick'), args.workers)[1])})")


def cmd_train(args) -> int:
    from ..training import resume_config, train

    if args.resume:  # the folder's own config; options may only repeat it (or grow episodes and runs)
        from ..training import resume_base

        base = resume_base(Path(args.out), args.accept_config)
        given = resolve_overrides(given_overrides(args), base)
        if args.preset is not None:
            preset = load_preset(args.preset)
            explicit = {(sec, key) for _, sec, key, _ in given}
            pdata = preset.to_dict()
            given = [(f"--preset {args.preset} ({sec}.{key} = {shown_value(val)})", sec, key, val)
                     for sec in ("agent", "scenario", "training") for key, val in pdata[sec].items()
                     if (sec, key) not in explicit and not (sec == "training" and key in ("episodes", "runs"))] + given
        cfg = resume_config(args.out, given, accept_config=args.accept_config)
    else:
        cfg = apply_overrides(load_preset(args.preset or "paper"), args)
    world = init = None
    if args.world == "pybullet":
        cfg, world, init = _pybullet_training(args, cfg)
    elif args.init is not None:
        pol = load_policy(args.init)
        cfg = cfg.replace(agent={"k": pol.k, "m": pol.m, "dtheta_deg": pol.dtheta_deg, "theta_th_deg": pol.theta_th_deg})
        init = {"H": pol.H.tolist(), "source": str(args.init)}
    limits = spec = None
    if getattr(args, "robot", None) is not None and world is None:
        if args.resume:
            raise PssimError("--robot: give it when a training starts; a resumed folder's config already holds "
                             "the limited turns")
        from robots.limits import limit_agent
        from robots.spec import load_robot

        spec = load_robot(args.robot)
        cfg, limits = limit_agent(cfg, spec, args.speed, args.dt)
    if args.safety == "on":
        cfg, world = _safe_training(args, cfg, world, spec)
    if not args.resume:
        check_training_size(cfg, args)
    if args.accept_config and not args.resume:
        raise PssimError("--accept-config applies only with --resume (it accepts an edited config.toml)")
    summary = train(cfg, args.out, workers=args.workers, resume=args.resume, force=args.force,
                    backend="interface" if world is not None else args.backend, command=command_line(),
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
        if args.safety == "on":
            from ..safety import SafetyGeometry

            print(f"  avoidance layer: {SafetyGeometry.from_dict(world['kwargs']['geometry']).line()} "
                  f"(the robot's twin; task in metres: R0 {cfg.scenario.R0:g} m, target "
                  f"({cfg.scenario.target[0]:g}, {cfg.scenario.target[1]:g}) m)")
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


def _safe_training(args, cfg: Config, world, spec) -> tuple[Config, dict[str, Any]]:
    """(config, world spec) for PS learning with the avoidance layer on (issue 24, item 5): the
    preset's task in the robot's metres and seconds (:func:`robots.limits.robot_training_scenario`),
    ``[safety]`` enabled, and the twin with the robot's sensors (:func:`pssim.safety.training_world`).
    ``spec``: the robot ``--robot`` loaded (None without it)."""
    if spec is None or args.resume or world is not None:
        raise PssimError("--safety on: give it with --robot ROBOT when a point-agent training starts (a resumed "
                         "folder trains on in its own world; --world pybullet does not run the layer yet)")
    import dataclasses

    from robots.limits import robot_training_scenario
    from robots.safety import robot_geometry

    safety = dataclasses.replace(cfg.safety, enabled=True)
    scen = robot_training_scenario(cfg.scenario, spec, args.speed, args.dt)
    cfg = cfg.replace(scenario=scen.to_dict(), safety=safety.to_dict())
    geo = robot_geometry(safety, spec)
    return cfg, {"factory": "pssim.safety:training_world", "kwargs": {"geometry": geo.to_dict()}}


def _pybullet_training(args, cfg: Config) -> tuple[Config, dict[str, Any], dict[str, Any] | None]:
    """(config, world spec, initial H) for PS learning inside PyBullet (issue 11, item 6b).

    The scenario and ``[physics]`` come from the preset (default ``validate_epuck``; another
    robot gets :func:`robots.world.robot_scenario` at the preset's N and steps); the policy's
    k, m, dtheta and theta_th from ``--init``; the learning parameters from the preset's agent."""
    from robots.spec import load_robot
    from robots.world import robot_scenario

    if args.resume:
        raise PssimError("--world pybullet with --resume: a folder records the world it trains in; resume it with "
                         "`pssim train --resume --out DIR` alone (it continues in PyBullet)")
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


def register(sub) -> None:
    """Add ``train`` to the pssim command line."""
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
    p.add_argument("--safety", choices=["on", "off"], default="off",
                   help="with --robot: train with the avoidance layer on, in the robot's point-agent twin (agents "
                        "are discs with its proximity sensors; the preset's task in its metres: one step is one "
                        "--dt at --speed; the World interface, about 300x slower than the kernel; default off)")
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
