"""Judge a validation's runs: per-seed summaries, aggregates over seeds, the verdicts and the report dict."""

from __future__ import annotations

import math

from pssim.policy import Policy, utc_now

from .common import FAIL, FORMAT, PASS, SERIES, VERSION, WORLDS
from .plan import ValidationPlan
from .verdicts import BOOTSTRAP_RESAMPLES, BOOTSTRAP_SEED, MIN_SEEDS, make_verdict, overall, seed_stat, verdicts
from .writing import COMPARED, PHYSICS_FIGURES, explain

#: figures aggregated in both worlds besides :data:`~evaluation.validate.writing.COMPARED`
EXTRA_AGGREGATES = ("wall_s", "nav_mean_speed_m_s", "nav_min_centre_distance_p5_m", "min_centre_distance_min_m",
                    "safety_acted_share")


def _ordered(results: list[dict]) -> list[dict]:
    return sorted(results, key=lambda r: (r["kind"], r["seed"]))


def runs_of(results: list[dict], dt: float) -> dict[str, list[dict]]:
    """{world: [per-seed summary]} in seed order, times in seconds (first/last arrival), success
    as 0/1 and the path in metres under its report name (the summaries gain these keys)."""
    runs: dict[str, list] = {w: [] for w in WORLDS}
    for r in _ordered(results):
        s = r["summary"]
        for key in ("first_arrival", "last_arrival"):
            s[f"{key}_s"] = None if s.get(key) is None else s[key] * dt
        s["success"] = float(bool(s.get("success")))
        s["mean_path_length_m"] = s.get("mean_path_length")
        runs[r["kind"]].append(s)
    return runs


def series_of(results: list[dict]) -> dict[str, dict[str, list]]:
    """{world: {series: [per-seed per-step list]}} in seed order (:data:`SERIES`)."""
    series = {w: {k: [] for k in SERIES} for w in WORLDS}
    for r in _ordered(results):
        for k in SERIES:
            series[r["kind"]][k].append(r["series"][k])
    return series


def aggregate(runs: dict[str, list[dict]]) -> dict[str, dict]:
    """{world: {figure: :func:`seed_stat`}}: the compared figures in both worlds, the physics
    figures (whole run and ``nav_``, navigation) in PyBullet."""
    agg: dict[str, dict] = {w: {} for w in WORLDS}
    for w in WORLDS:
        for key in [c[0] for c in COMPARED] + list(EXTRA_AGGREGATES):
            agg[w][key] = seed_stat([s.get(key) for s in runs[w]])
    for key, _ in PHYSICS_FIGURES:
        agg["pybullet"][key] = seed_stat([s.get(key) for s in runs["pybullet"]])
        agg["pybullet"][f"nav_{key}"] = seed_stat([s.get(f"nav_{key}") for s in runs["pybullet"]])
    return agg


def robot_verdicts(plan: ValidationPlan) -> list[dict]:
    """The verdicts on the robot itself, first in the report: its collision geometry (when a mesh
    is missing) and its calibration (when it ran)."""
    out = []
    if plan.missing_collision:
        line = plan.missing_collision_line
        if plan.settings.allow_missing_collision:
            out.append(make_verdict("collision_geometry", "collision geometry", PASS,
                                    f"ALLOWED by --allow-missing-collision: {line}", tolerance=None, kind="robot file"))
        else:
            out.append(make_verdict("collision_geometry", "collision geometry", FAIL,
                                    f"{line}; fix the path or pass --allow-missing-collision", tolerance=None,
                                    kind="robot file", reason=line))
    calib = plan.calibration
    if calib is not None:
        cv = calib["verdict"]
        outcome = FAIL if cv == FAIL else PASS
        bad = [ln for ln in calib["lines"] if ln.split(" ", 1)[0] in (FAIL, "WARN")]
        tail = f"{cv or 'n/a'}" + (f"; {'; '.join(bad)}" if bad else f" ({len(calib['lines'])} checks, see the report)")
        out.append(make_verdict("calibration", "robot calibration", outcome, tail, tolerance=None, kind="calibration",
                                reason=None if outcome == PASS else "; ".join(
                                    ln for ln in calib["lines"] if ln.startswith(FAIL))))
    return out


def decider_block(decider, runs: dict) -> tuple[dict, float | None]:
    """The report's ``policy`` block and largest commanded turn (degrees per period): a PS
    policy's m x dtheta, a controller's description and the largest turn it returned."""
    if isinstance(decider, Policy):
        return ({"k": decider.k, "m": decider.m, "dtheta_deg": decider.dtheta_deg,
                 "theta_th_deg": decider.theta_th_deg, "provenance": decider.provenance},
                (decider.m - 1) / 2 * decider.dtheta_deg)
    desc = decider.describe() if callable(getattr(decider, "describe", None)) else {}
    turns = [r["largest_turn_deg"] for w in WORLDS for r in runs[w] if r.get("largest_turn_deg") is not None]
    return ({"controller": getattr(decider, "name", type(decider).__name__), "k": int(getattr(decider, "k", 0) or 0),
             "m": int(decider.m), "describe": desc}, max(turns) if turns else None)


def safety_block(plan: ValidationPlan, runs: dict) -> dict:
    """The report's ``safety``: the layer's geometry and one line, how often it acted in each
    world (mean share of robot-periods over seeds), what the sensors cost, and the firmware."""
    geo = plan.safety
    out = {**(geo.describe() if geo is not None else {"enabled": False}),
           "line": geo.line() if geo is not None else "avoidance layer: off"}
    for w in WORLDS:
        vals = [r.get("safety_acted_share") for r in runs[w] if r.get("safety_acted_share") is not None]
        out[f"acted_share_{w}"] = sum(vals) / len(vals) if vals else None
    cost = [r.get("sensor_ms_per_step") for r in runs["pybullet"] if r.get("sensor_ms_per_step")]
    out["sensor_ms_per_step"] = sum(cost) / len(cost) if cost else None
    out["firmware"] = plan.firmware
    if plan.firmware is not None:
        runs_pb = runs["pybullet"]
        out["firmware_decisions"] = sum(r.get("firmware_decisions", 0) for r in runs_pb)
        out["firmware_action_mismatches"] = sum(r.get("firmware_action_mismatches", 0) for r in runs_pb)
    if plan.notes.get("safety"):
        out["line"] += f" ({plan.notes['safety']})"
    return out


def _report(plan: ValidationPlan, runs: dict, agg: dict, vlist: list[dict]) -> dict:
    sc, spec, s = plan.scenario, plan.spec, plan.settings
    policy_block, largest_turn = decider_block(plan.policy, runs)
    user_robot = dict(spec.to_dict())
    user_robot["urdf"] = plan.user_file
    return {
        "format": FORMAT, "version": VERSION, "created": utc_now(),
        "robot": user_robot, "robot_argument": plan.robot_path,
        "scenario": sc.to_dict(), "scenario_notes": plan.notes, "physics": plan.physics.to_dict(),
        "policy": policy_block, "safety": safety_block(plan, runs),
        "perception": plan.perception.to_dict(), "arena": plan.arena.to_dict(),
        "actuation": plan.actuation.to_dict(), "faults": plan.faults.to_dict(),
        "sigma_deg": s.sigma_deg, "seeds": plan.seeds, "steps": sc.steps, "workers": s.workers,
        "max_turn_per_period_deg": math.degrees(spec.max_turn_per_period(sc.v, sc.dt)),
        "largest_commanded_turn_deg": largest_turn,
        "diameter_m": 2 * spec.footprint_radius,
        "tolerances": plan.tolerances, "min_seeds": MIN_SEEDS,
        "bootstrap": {"resamples": BOOTSTRAP_RESAMPLES, "seed": BOOTSTRAP_SEED, "level": 0.95},
        "runs": runs, "aggregate": agg, "verdicts": vlist, "calibration": plan.calibration,
        "outcome": overall(vlist), "prepared_changes": plan.prepared_changes,
        "files": {}, "wall_s": None,
    }


def judge(plan: ValidationPlan, results: list[dict]) -> dict:
    """The report of a plan's run results (:func:`evaluation.validate.validate` documents its keys):
    the robot's verdicts, then the twin-vs-PyBullet and PyBullet-only ones, the outcome and the
    plain-language summary. Writes nothing; ``files`` is empty and ``wall_s`` None."""
    runs = runs_of(results, plan.scenario.dt)
    agg = aggregate(runs)
    vlist = robot_verdicts(plan) + verdicts(runs, plan.tolerances, v=plan.scenario.v,
                                            diameter=2 * plan.spec.footprint_radius)
    report = _report(plan, runs, agg, vlist)
    report["passed"] = report["outcome"] == PASS
    report["summary"] = explain(report)
    return report


__all__ = ["judge", "runs_of", "series_of", "aggregate", "robot_verdicts", "decider_block", "safety_block",
           "EXTRA_AGGREGATES"]
