"""``pssim robots list``, ``pssim robots inspect FILE`` and ``pssim robots calibrate`` (``pssim validate``: :mod:`.validate`).

The only module of the robots features that prints (the library logs). Imported by
:mod:`pssim.cli`; a build without pybullet/yourdfpy shows a one-line error for these commands.
"""

from __future__ import annotations

import argparse
import json
import math

from .common import positive_float, positive_int
from ..errors import PssimError


class _MissingDependency(PssimError):
    pass


def need_physics() -> None:
    """Refuse, in one line, a command that needs the physics extra when it is not installed."""
    try:
        from robots import require_physics

        require_physics()
    except ImportError as exc:
        raise _MissingDependency(f"this command needs the physics extra ({exc.name} is missing): "
                                 "pip install 'pssim[physics]'") from None


def add_overrides(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("robot overrides (for values the URDF lacks or states wrongly)")
    g.add_argument("--wheel-radius", type=positive_float("--wheel-radius"), metavar="M", help="wheel radius, metres (mesh wheels)")
    g.add_argument("--track", type=positive_float("--track"), metavar="M", help="distance between the wheels, metres")
    g.add_argument("--max-wheel-speed", type=positive_float("--max-wheel-speed"), metavar="RAD_S", help="wheel speed limit, rad/s")
    g.add_argument("--max-effort", type=positive_float("--max-effort"), metavar="NM", help="wheel motor torque limit, N m")
    g.add_argument("--left-joint", metavar="NAME", help="left wheel joint (with --right-joint)")
    g.add_argument("--right-joint", metavar="NAME", help="right wheel joint (with --left-joint)")


def overrides_of(args) -> dict:
    keys = ("wheel_radius", "track", "max_wheel_speed", "max_effort", "left_joint", "right_joint")
    out = {k: getattr(args, k) for k in keys if getattr(args, k, None) is not None}
    for k in ("wheel_radius", "track", "max_wheel_speed", "max_effort"):
        if k in out and not (math.isfinite(out[k]) and out[k] > 0):
            raise PssimError(f"--{k.replace('_', '-')} must be a positive number, got {out[k]!r}")
    return out


def _default_v(spec) -> float:
    return round(min(0.1, 0.78 * spec.max_speed), 4)


def _cmd_list(args) -> int:
    need_physics()
    from robots.spec import load_robot, shipped_robots

    rows = []
    for name in shipped_robots():
        s = load_robot(name)
        v = _default_v(s)
        rows.append({"name": name, "wheel_radius_mm": s.wheel_radius * 1000, "track_mm": s.track * 1000,
                     "diameter_mm": 2 * s.footprint_radius * 1000, "mass_kg": s.mass, "max_speed": s.max_speed,
                     "v": v, "max_turn_deg": math.degrees(s.max_turn_per_period(v, args.dt))})
    if args.json:
        print(json.dumps(rows))
        return 0
    print(f"{'robot':<9} {'wheel r':>8} {'track':>7} {'diam.':>7} {'mass':>7} {'top speed':>10} "
          f"{'largest turn per ' + format(args.dt, 'g') + ' s':>28}")
    for r in rows:
        print(f"{r['name']:<9} {r['wheel_radius_mm']:6.1f}mm {r['track_mm']:5.0f}mm {r['diameter_mm']:5.0f}mm "
              f"{r['mass_kg']:5.3f}kg {r['max_speed']:7.3f}m/s {r['max_turn_deg']:15.2f} deg at {r['v']:g} m/s")
    return 0


def _cmd_inspect(args) -> int:
    need_physics()
    from robots.prepare import prepare_urdf
    from robots.spec import load_robot, resolve_robot

    spec = load_robot(args.file, **overrides_of(args))
    prep = prepare_urdf(resolve_robot(args.file))
    prep.cleanup()
    v = args.v if args.v is not None else _default_v(spec)
    if v <= 0:
        raise PssimError(f"--speed must be > 0, got {v}")
    turn = spec.max_turn_per_period(v, args.dt)
    info = spec.to_dict()
    info.update({"v": v, "dt": args.dt, "max_turn_rate_rad_s": spec.max_turn_rate(v),
                 "max_turn_per_period_deg": math.degrees(turn), "prepared_changes": prep.changes,
                 "missing_collision": prep.missing_collision})
    if args.json:
        print(json.dumps(info))
        return 0
    sides = "skid steer, two wheels per side" if spec.skid_steer else "two wheels"
    print(f"robot {spec.name!r} from {spec.urdf}")
    print(f"  root link       {spec.root_link}")
    print(f"  drive           differential, {sides}")
    print(f"  left wheel(s)   {', '.join(spec.left_joints)}   right wheel(s) {', '.join(spec.right_joints)}")
    rl, rr = spec.wheel_radii
    if rl == rr:
        print(f"  wheel radius    {spec.wheel_radius * 1000:.2f} mm")
    else:
        print(f"  wheel radius    left {rl * 1000:.2f} mm, right {rr * 1000:.2f} mm (each side converted with its own)")
    print(f"  track           {spec.track * 1000:.2f} mm between the wheels' ground contact points"
          + (f" (joint origins: {spec.track_joints_m * 1000:.2f} mm)"
             if abs(spec.track_joints_m - spec.track) > 1e-6 else ""))
    if spec.skid_steer or spec.effective_track_m != spec.track:
        print(f"  effective track {spec.effective_track_m * 1000:.2f} mm (what the drive uses"
              + ("; set" if "effective_track" in spec.overrides else "; = geometric until calibrated") + ")")
    if spec.ground_links:
        clear = dict(spec.link_clearance_m)
        print("  casters/skids   " + ", ".join(f"{n} ({clear[n] * 1000:+.1f} mm)" for n in spec.ground_links)
              + ": friction physics.caster_friction (default 0)")
    print(f"  wheel limit     {spec.max_wheel_speed:.4g} rad/s (top speed {spec.max_speed:.4g} m/s)")
    print(f"  motor effort    {spec.max_effort:.4g} N m")
    print(f"  footprint       radius {spec.footprint_radius * 1000:.1f} mm (diameter {2 * spec.footprint_radius * 1000:.1f} mm)")
    print(f"  mass            {spec.mass:.4g} kg" + (f"; links without inertial: {', '.join(spec.massless_links)}"
                                                   if spec.massless_links else ""))
    if spec.overrides:
        print(f"  overridden      {', '.join(spec.overrides)}")
    if turn > 0:
        print(f"  largest turn    {math.degrees(turn):.2f} deg per {args.dt:g} s period at {v:g} m/s "
              f"({math.degrees(spec.max_turn_rate(v)):.1f} deg/s)")
    else:
        print(f"  largest turn    none: {v:g} m/s is above the top speed {spec.max_speed:.4g} m/s")
    for line in spec.substitutions:
        print(f"  substitution    {line}")
    for c in prep.changes:
        if c not in spec.substitutions:
            print(f"  for PyBullet    {c}")
    if prep.missing_collision:
        print(f"  WARNING         {prep.missing_collision_line()}: calibrate and validate FAIL on it unless "
              "--allow-missing-collision")
    from robots.physics import file_contacts

    for link, vals in file_contacts(resolve_robot(args.file)).items():
        print(f"  contact         {link}: " + ", ".join(f"{k} {v:g}" for k, v in vals.items())
              + " (from the file; physics.wheel_friction / caster_friction override it when set)")
    for w in spec.warnings:
        print(f"  WARNING         {w}")
    return 0


def _cmd_calibrate(args) -> int:
    need_physics()
    from robots.calibrate import DEFAULT_TOLERANCES, calibrate
    from robots.physics import PhysicsConfig

    tol = {}
    for item in args.tol or []:
        key, sep, val = item.partition("=")
        if not sep or key not in DEFAULT_TOLERANCES:
            raise PssimError(f"--tol {item!r}: expected KEY=VALUE with KEY one of {', '.join(DEFAULT_TOLERANCES)}")
        try:
            tol[key] = float(val)
        except ValueError:
            raise PssimError(f"--tol {item!r}: {val!r} is not a number") from None
    physics = {}
    if args.solver_iterations is not None:
        physics["solver_iterations"] = args.solver_iterations
    if args.solver_residual_threshold is not None:
        physics["solver_residual_threshold"] = args.solver_residual_threshold
    if args.hz is not None:
        if not args.hz > 0:
            raise PssimError(f"--hz must be > 0, got {args.hz}")
        physics["timestep"] = 1.0 / args.hz
    overrides = overrides_of(args)
    for key in ("effective_track", "wheel_radius_left", "wheel_radius_right"):
        val = getattr(args, key, None)
        if val is not None:
            if not (math.isfinite(val) and val > 0):
                raise PssimError(f"--{key.replace('_', '-')} must be a positive number, got {val!r}")
            overrides[key] = val
    result = calibrate(args.robot, PhysicsConfig(**physics), v=args.v, dt=args.dt, tolerances=tol,
                       cache=not args.no_cache, robot_overrides=overrides,
                       compare_iterations=args.compare_iterations, auto_solver=not args.fixed_solver,
                       allow_missing_collision=args.allow_missing_collision)
    if args.json:
        print(json.dumps(result.to_dict()))
    else:
        d = result.to_dict()
        st = d["settings"]
        ph = st["physics"]
        thr = ph.get("solver_residual_threshold", 1e-7)
        print(f"calibration of {result.robot!r} ({result.urdf}) at {st['v']:g} m/s, period {st['dt']:g} s, "
              f"{ph['solver_iterations']} solver iterations" + ("" if thr == 1e-7 else f", residual threshold {thr:g}")
              + f", {st.get('headings', 2)} start headings" + (" (cached)" if result.cached else ""))
        if result.missing_collision:  # first, whatever else is said
            print(result.checks[0]["line"])
        print(f"  {'':<28} {'file':>10} {'measured':>10}")
        rows = [("wheel radius, mm", d["radius_m"], 1000), ("  left, mm", d["radius_left_m"], 1000),
                ("  right, mm", d["radius_right_m"], 1000), ("track, mm", d["track_m"], 1000),
                ("largest turn per period, deg", d["max_turn_per_period_deg"], 1)]

        def fig(x, k, fmt=".2f"):
            return format(x * k, fmt) if (result.health_ok and x is not None) else "n/a"

        for label, fm, k in rows:
            print(f"  {label:<28} {fm['file'] * k:>10.2f} {fig(fm['measured'], k):>10}")
        print(f"  yaw drift {fig(d['drift_deg_per_min'], 1, '+.3f')} deg/min, lateral drift "
              f"{fig(d['lateral_drift_m'], 1000, '+.1f')} mm, speed ratio {fig(d['speed_ratio'], 1, '.4f')}, "
              f"turn gain {fig(d['turn_gain'], 1, '.4f')}")
        if not result.health_ok:
            print("  (a health check failed: the derived figures mean nothing and are not shown)")
        for c in result.contacts:
            parts = [f"{k.replace('_friction', '')} {v['value']:g} ({v['source']})"
                     for k, v in c.items() if isinstance(v, dict)]
            print(f"  contact {c['role']:<6} {c['link']}: " + ", ".join(parts))
        for line in result.lines[1 if result.missing_collision else 0:]:
            print(line)
        if result.diagnosis:
            print(f"diagnosis: {result.diagnosis}")
        print(result.verdict)
    return 1 if (args.strict and result.verdict == "FAIL") else 0


def register(subparsers) -> None:
    """Add ``robots list``, ``robots inspect`` and ``robots calibrate`` to the pssim command line."""
    p = subparsers.add_parser("robots", help="list the shipped robots or inspect any differential-drive URDF")
    rsub = p.add_subparsers(dest="robots_command", metavar="SUBCOMMAND", parser_class=type(p))
    pl = rsub.add_parser("list", help="the shipped robots and their limits")
    pl.add_argument("--dt", type=positive_float("--dt"), default=0.1, help="control period for the turn limit, s (default 0.1)")
    pl.add_argument("--json", action="store_true", help="one JSON line")
    pl.set_defaults(func=_cmd_list)
    pi = rsub.add_parser("inspect", help="what a URDF says: wheels, radius, track, limits, footprint, turn limit")
    pi.add_argument("file", metavar="FILE", help="a URDF file or a shipped robot's name")
    pi.add_argument("--speed", dest="v", type=positive_float("--speed"), help="speed for the turn limit, m/s (default min(0.1, 0.78 x top speed))")
    pi.add_argument("--dt", type=positive_float("--dt"), default=0.1, help="control period, s (default 0.1)")
    pi.add_argument("--json", action="store_true", help="one JSON line")
    add_overrides(pi)
    pi.set_defaults(func=_cmd_inspect)
    pc = rsub.add_parser("calibrate", help="drive one robot alone in PyBullet: effective radius and track, drift, "
                                           "speed ratio, turn gain, next to what the file says (PASS/WARN/FAIL)")
    pc.add_argument("robot", metavar="ROBOT", help="a shipped robot's name or a URDF file")
    pc.add_argument("--speed", dest="v", type=positive_float("--speed"), help="m/s (default min(0.1, 0.78 x top speed))")
    pc.add_argument("--dt", type=positive_float("--dt"), default=0.1, help="control period, s (default 0.1)")
    pc.add_argument("--solver-iterations", type=positive_int("--solver-iterations"),
                    help="physics solver iterations (default: PhysicsConfig's)")
    pc.add_argument("--hz", type=float, help="physics rate (default 240)")
    pc.add_argument("--solver-residual-threshold", type=float, metavar="R",
                    help="Bullet's solverResidualThreshold (default 1e-7; 0 = run every iteration)")
    pc.add_argument("--fixed-solver", action="store_true",
                    help="measure only at the given solver settings (default: raise them while the drift fails, "
                         "and report what was used; validate runs with it)")
    pc.add_argument("--allow-missing-collision", action="store_true",
                    help="a collision mesh that cannot be found is a WARN on the first line instead of a FAIL")
    pc.add_argument("--compare-iterations", action="store_true",
                    help="measure again at twice the solver iterations; WARN when radius, track or drift move")
    pc.add_argument("--tol", action="append", metavar="KEY=VALUE",
                    help="a tolerance, e.g. radius_pass_rel=0.02 or drift_pass_deg_per_min=0.5 (repeatable)")
    pc.add_argument("--no-cache", action="store_true", help="measure even when a cached result exists (stores none)")
    pc.add_argument("--strict", action="store_true", help="exit with status 1 when the verdict is FAIL")
    pc.add_argument("--json", action="store_true", help="one JSON object")
    g = add_overrides(pc) or pc.add_argument_group("drive overrides (e.g. what a calibration measured)")
    g.add_argument("--effective-track", type=float, metavar="M", help="track the drive turns with, metres (skid steer)")
    g.add_argument("--wheel-radius-left", type=float, metavar="M", help="left wheel radius, metres")
    g.add_argument("--wheel-radius-right", type=float, metavar="M", help="right wheel radius, metres")
    pc.set_defaults(func=_cmd_calibrate)
    p.set_defaults(func=lambda args: (p.print_help(), 2)[1])
