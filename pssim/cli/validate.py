"""``pssim validate``: one policy or controller in the point-agent twin and in PyBullet, side by
side (:func:`evaluation.validate.validate`), with the avoidance layer (``--safety``), firmware
in the loop (``--firmware``) and a user's controller (``--controller``)."""

from __future__ import annotations

import json

from .common import add_deprecated_alias, add_workers_option, positive_float, positive_int
from .robots import add_overrides, need_physics, overrides_of
from ..errors import PssimError


#: today's validate defaults, used where neither the command line nor --preset gives a value
#: (steps and target None: evaluation.validate.decidable_scenario sizes them for the robot)
_VALIDATE_DEFAULTS = {"robot": "epuck", "n": 20, "steps": None, "dt": 0.1, "target": None, "sigma": 0.0}
#: --tol-* options and the DEFAULT_TOLERANCES key each sets
_TOL_OPTIONS = {"tol_polarization": "polarization", "tol_elongation": "elongation", "tol_arrival": "arrival",
                "tol_success": "success", "tol_path": "path", "tol_speed_ratio": "speed_ratio",
                "tol_contacts": "contacts", "tol_impact_speed": "impact_speed", "tol_min_distance": "min_distance",
                "tol_saturation": "saturation", "tol_turn": "turn", "tol_stuck": "stuck", "tol_tipped": "tipped"}
_ROBOT_KEYS = ("name", "wheel_radius", "track", "max_wheel_speed", "max_effort", "left_joint", "right_joint")


def _validate_settings(args) -> dict:
    """Command line > ``--preset`` ([scenario], [agent] sigma_deg, [robot], [physics]) > defaults."""
    from robots.physics import PhysicsConfig

    from ..config import load_preset

    scen, robot, physics, sigma, cfg = {}, {}, {}, None, None
    if args.preset:
        cfg = load_preset(args.preset)
        sc = cfg.scenario
        if any(sc.target_velocity):
            raise PssimError(f"{args.preset}: [scenario] target_velocity: validate runs a static target")
        scen = {"n": sc.N, "steps": sc.steps, "v": sc.v, "dt": sc.dt, "r0": sc.R0, "target": sc.target,
                "arrival_radius": sc.arrival_radius, "min_separation": sc.min_separation}
        sigma = cfg.agent.sigma_deg
        robot = cfg.robot.to_dict()
        unknown = [k for k in robot if k not in _ROBOT_KEYS]
        if unknown:
            raise PssimError(f"{args.preset}: [robot] unknown key {unknown[0]!r}; known: {', '.join(_ROBOT_KEYS)}")
        physics = cfg.physics.to_dict()
    out = {}
    for key in ("n", "steps", "v", "dt", "r0", "target", "arrival_radius", "min_separation"):
        val = getattr(args, key)
        out[key] = val if val is not None else scen.get(key, _VALIDATE_DEFAULTS.get(key))
    out["sigma"] = args.sigma if args.sigma is not None else (sigma if sigma is not None else 0.0)
    out["robot"] = args.robot or robot.pop("name", None) or _VALIDATE_DEFAULTS["robot"]
    robot.pop("name", None)
    out["overrides"] = {**robot, **overrides_of(args)}
    if args.hz is not None:
        if args.hz <= 0:
            raise PssimError(f"--hz must be > 0, got {args.hz}")
        physics["timestep"] = 1.0 / args.hz
    for key in ("solver_iterations", "solver_residual_threshold", "saturation"):
        if getattr(args, key) is not None:
            physics[key] = getattr(args, key)
    try:
        out["physics"] = PhysicsConfig.from_dict(physics)
    except PssimError as exc:
        raise PssimError(f"{args.preset}: {exc}" if args.preset else str(exc)) from None
    # [perception] and [arena] (docs/model.md, section 16), checked against the scenario validate builds
    out["perception"] = cfg.perception if cfg is not None else None
    out["arena"] = cfg.arena if cfg is not None else None
    # [actuation] and [faults] (docs/physics.md, section 17)
    out["actuation"] = cfg.actuation if cfg is not None else None
    out["faults"] = cfg.faults if cfg is not None else None
    out["safety"] = cfg.safety if cfg is not None else None  # [safety] (docs/physics.md, section 19)
    return out


def safety_arg(args, preset_safety=None, default=None):
    """The [safety] of ``--safety on|off`` (and a preset's [safety] when it turns the layer on):
    None leaves the command's default."""
    from ..config.safety import SafetyConfig

    base = preset_safety if preset_safety is not None and preset_safety.enabled else None
    choice = getattr(args, "safety", None)
    if choice is None:
        return base if base is not None else default
    if choice == "off":
        return SafetyConfig(enabled=False)
    return base if base is not None else SafetyConfig(enabled=True)


def add_safety_options(p, default: str) -> None:
    """``--safety on|off`` and ``--firmware DIR`` (docs/physics.md, section 19)."""
    g = p.add_argument_group("avoidance layer and firmware (docs/physics.md, section 19)")
    g.add_argument("--safety", choices=["on", "off"],
                   help=f"the avoidance layer under the policy: proximity sensors, slow down and turn away "
                        f"(default {default}; a preset's [safety] with enabled = true sets its sensors)")
    g.add_argument("--firmware", metavar="DIR",
                   help="drive the PyBullet robots through the C that `pssim export --format c --out DIR` wrote, "
                        "with the layer in C, compiled here with the system C compiler (needs the layer on)")


def decider_arg(args):
    """The policy of ``--policy`` or the controller of ``--controller`` (one of them)."""
    from ..policy import load_policy
    from .options import controller_arg

    ctrl = controller_arg(args)
    if ctrl is not None and getattr(args, "firmware", None):
        raise PssimError("--firmware runs an exported PS policy: it does not take --controller")
    return ctrl if ctrl is not None else load_policy(args.policy)


def _cmd_validate(args) -> int:
    need_physics()
    from evaluation.validate import ValidationSettings, validate

    policy = decider_arg(args)
    st = _validate_settings(args)
    tol = {key: getattr(args, opt) for opt, key in _TOL_OPTIONS.items()}
    settings = ValidationSettings(
        n=st["n"], seeds=args.seeds, steps=st["steps"], out_dir=args.out, v=st["v"], dt=st["dt"], R0=st["r0"],
        target=None if st["target"] is None else tuple(st["target"]), arrival_radius=st["arrival_radius"],
        min_separation=st["min_separation"], physics=st["physics"], robot_overrides=st["overrides"],
        sigma_deg=st["sigma"], tolerances=tol, progress=not (args.no_progress or args.json), workers=args.workers,
        force=args.force, short_run=args.short_run, calibrate=not args.no_calibrate, perception=st["perception"],
        arena=st["arena"], actuation=st["actuation"], faults=st["faults"],
        allow_missing_collision=args.allow_missing_collision, safety=safety_arg(args, st["safety"]),
        firmware=args.firmware)
    report = validate(policy, st["robot"], settings)
    if args.json:
        agg = report["aggregate"]
        print(json.dumps({"outcome": report["outcome"], "passed": report["passed"], "out": args.out,
                          "files": report["files"], "robot": report["robot"]["name"],
                          "robot_file": report["robot"]["urdf"], "seeds": report["seeds"], "steps": report["steps"],
                          "summary": report["summary"], "safety": report["safety"]["line"],
                          "verdicts": [{k: v[k] for k in ("check", "outcome", "twin", "pybullet", "difference",
                                                            "interval", "tolerance", "passed", "line")}
                                       for v in report["verdicts"]],
                          "kinematic": {k: s["mean"] for k, s in agg["kinematic"].items()},
                          "pybullet": {k: s["mean"] for k, s in agg["pybullet"].items()}}))
    else:
        for v in report["verdicts"]:
            print(v["line"])
        print(report["safety"]["line"])
        print(f"{report['outcome']}: report in {args.out}/validation.md")
    return 1 if (args.strict and report["outcome"] != "PASS") else 0


def register(subparsers) -> None:
    """Add ``validate`` to the pssim command line."""
    pv = subparsers.add_parser("validate", help="run one policy in the point-agent twin and in PyBullet, side by side")
    pv.add_argument("--policy", help="policy file (default: the shipped policy)")
    from .options import add_controller_options

    add_controller_options(pv)
    add_safety_options(pv, "on, unless the preset sets [actuation] or [faults]")
    pv.add_argument("--preset", metavar="FILE.toml",
                    help="a validation scenario as a preset (name or TOML file with [scenario], [robot], [physics], "
                         "e.g. validate_epuck); options given here win over it")
    pv.add_argument("--robot", help="shipped robot name or URDF path (default epuck)")
    pv.add_argument("--n", type=positive_int("--n"), help="robots (default 20)")
    pv.add_argument("--seeds", type=positive_int("--seeds"), default=10,
                    help="seeds 0..S-1 (default 10; fewer than 3 give INCONCLUSIVE verdicts)")
    pv.add_argument("--steps", type=positive_int("--steps"),
                    help="control steps (default: twice what the twin needs to arrive, rounded up to 100)")
    pv.add_argument("--short-run", choices=["refuse", "extend", "warn"], default="refuse",
                    help="when --steps is too few for the twin to arrive: refuse (default), extend to enough, "
                         "or warn and keep it")
    pv.add_argument("--no-calibrate", action="store_true", help="skip the robot's calibration (robots calibrate)")
    pv.add_argument("--out", required=True, help="output folder (must be empty unless --force)")
    pv.add_argument("--force", action="store_true", help="write into a non-empty output folder")
    add_workers_option(pv)
    pv.add_argument("--json", action="store_true", help="print one machine-readable summary on stdout")
    pv.add_argument("--strict", action="store_true", help="exit with status 1 unless the outcome is PASS "
                    "(a FAIL or INCONCLUSIVE verdict)")
    pv.add_argument("--no-progress", action="store_true", help="no progress bar")
    g = pv.add_argument_group("scenario in metres and seconds")
    g.add_argument("--speed", dest="v", type=positive_float("--speed"), help="speed, m/s (default min(0.1, 0.78 x top speed); e-puck 0.1)")
    g.add_argument("--dt", type=positive_float("--dt"), help="control period T, s (default 0.1)")
    g.add_argument("--r0", type=float, help="start disc radius, m (default: robots fill 15%% of it)")
    g.add_argument("--target", type=float, nargs=2, metavar=("X", "Y"),
                   help="target, m (default (a, a), a = max(30 s x v, 1.41 (R0 + arrival radius)); e-puck 3 3)")
    g.add_argument("--arrival-radius", type=float, help="m (default 3 body diameters)")
    g.add_argument("--min-separation", type=float, help="start spacing, m (default 1.2 body diameters)")
    g.add_argument("--sigma", type=float, help="sensory noise, degrees (default 0)")
    g = pv.add_argument_group("physics")
    g.add_argument("--hz", type=float, help="physics rate (default 240)")
    g.add_argument("--solver-iterations", type=int, help="constraint solver iterations per physics step (default 30; "
                   "raised when the calibration raised it)")
    g.add_argument("--solver-residual-threshold", type=float, help="Bullet's solverResidualThreshold (default 1e-7)")
    g.add_argument("--allow-missing-collision", action="store_true",
                   help="run a robot whose collision mesh cannot be found (said on the first verdict line)")
    g.add_argument("--saturation", choices=["curvature", "clip"],
                   help="at the wheel limit: keep the commanded curvature (slow down) or clip each wheel")
    # the wheel torque limit is --max-effort (robot overrides, below), as in robots inspect and calibrate
    add_deprecated_alias(g, "--motor-force", "--max-effort", "max_effort", type=positive_float("--motor-force"))
    g = pv.add_argument_group("verdict tolerances")
    g.add_argument("--tol-polarization", type=float, help="absolute (default 0.05)")
    g.add_argument("--tol-elongation", type=float, help="relative, steady-window median (default 0.25)")
    g.add_argument("--tol-arrival", type=float, help="relative, first arrival (default 0.2)")
    g.add_argument("--tol-success", type=float, help="absolute, success rate (default 0.2)")
    g.add_argument("--tol-path", type=float, help="relative, path until arrival (default 0.15)")
    g.add_argument("--tol-speed-ratio", type=float, help="PyBullet/twin speed within 1 +/- this (default 0.2)")
    g.add_argument("--tol-contacts", type=float, help="contacts per robot-minute while navigating, at most (default 1)")
    g.add_argument("--tol-impact-speed", type=float, help="95th percentile impact speed, at most this x v (default 1)")
    g.add_argument("--tol-min-distance", type=float,
                   help="5th percentile of 1 + the closest pair's footprint gap / diameter, at least this "
                        "(1 = touching; default 0.9)")
    g.add_argument("--tol-saturation", type=float, help="share of commands beyond the wheel limit, at most (default 0.1)")
    g.add_argument("--tol-turn", type=float, help="achieved/planned turn within 1 +/- this (default 0.1)")
    g.add_argument("--tol-stuck", type=float, help="share of robot time stuck, at most (default 0.05)")
    g.add_argument("--tol-tipped", type=int, help="tipped robots allowed (default 0)")
    add_overrides(pv)
    pv.set_defaults(func=_cmd_validate)

