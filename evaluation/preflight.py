"""``pssim preflight ROBOT --policy P --out DIR``: is this policy ready for these robots?

Steps, each written to ``DIR/steps/NAME.json`` when it finishes (a rerun with the same folder
skips the finished ones, so an interrupted preflight resumes where it stopped):

1. ``calibrate``: :func:`robots.calibrate.calibrate` (PASS / WARN / FAIL);
2. ``validate``: :func:`evaluation.validate.validate` at ``seeds`` seeds with the avoidance
   layer on (``DIR/validate``);
3. ``stress``: :func:`evaluation.stress.stress` with ``suite`` (``default``; ``quick`` for tests),
   the layer on;
4. ``export``: ``pssim_policy.h`` (``DIR/firmware``);
5. ``firmware``: that header and the layer compiled (system C compiler), run beside the Python
   controller on one seed: the actions must agree step for step.

``DIR/report.html`` opens with a plain verdict, "ready", "ready with limits: ..." or "not ready:
...", and the three findings that decide it, each linked to its section; ``DIR/preflight.json``
holds the same data.
"""

from __future__ import annotations

import html
import json
import time
from pathlib import Path
from typing import Any

from pssim.config.safety import SafetyConfig
from pssim.errors import PssimError

STEPS = ("calibrate", "validate", "stress", "export", "firmware")
#: verdicts whose FAIL means the robots are not safe or not drivable (not ready)
BLOCKING = ("contact", "impact", "wheel limit", "tipped", "calibration", "stuck")


class PreflightError(PssimError):
    """A bad preflight request (one line)."""


def _done(out: Path, name: str) -> dict | None:
    p = out / "steps" / f"{name}.json"
    return json.loads(p.read_text(encoding="utf-8")) if p.is_file() else None


def _save(out: Path, name: str, data: dict) -> dict:
    d = out / "steps"
    d.mkdir(parents=True, exist_ok=True)
    tmp = d / f".{name}.json.tmp"
    tmp.write_text(json.dumps(data, indent=1, default=str), encoding="utf-8")
    tmp.replace(d / f"{name}.json")
    return data


def preflight(robot: str, policy_path: str | None, out_dir: str | Path, *, seeds: int = 10, suite: str = "default",
              n: int = 20, steps: int | None = None, progress: bool = False, log=None, controller: Any = None,
              workers: int = 1) -> dict:
    """Run the steps (skipping finished ones), write ``report.html`` and ``preflight.json``; return the summary.

    ``controller``: a controller of the protocol (docs/controllers.md) instead of the policy of
    ``policy_path``: calibrate, validate and stress run it; export and firmware do not apply
    (they are a PS policy's) and say so."""
    from pssim.policy import load_policy

    if controller is not None and policy_path is not None:
        raise PreflightError("give a policy or a controller, not both")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    decider = controller if controller is not None else load_policy(policy_path)
    say = log or (lambda s: None)
    t0 = time.perf_counter()
    ctx = {"robot": robot, "decider": decider, "policy_path": policy_path, "out": out, "seeds": seeds,
           "suite": suite, "n": n, "steps": steps, "progress": progress, "workers": workers, "say": say}
    res: dict[str, Any] = {}
    for name, step in zip(STEPS, (_calibrate, _validate, _stress, _export, _firmware)):
        res[name] = _done(out, name)
        if res[name] is None:
            res[name] = _save(out, name, step(ctx))
    summary = judge(res)
    summary["wall_s_this_run"] = time.perf_counter() - t0
    (out / "preflight.json").write_text(json.dumps({"summary": summary, "steps": res}, indent=1, default=str),
                                        encoding="utf-8")
    who = policy_path if controller is None else f"controller {getattr(controller, 'name', type(controller).__name__)}"
    (out / "report.html").write_text(report_html(robot, who, summary, res), encoding="utf-8")
    return summary


def _calibrate(ctx: dict) -> dict:
    ctx["say"]("preflight: calibrate")
    from robots.calibrate import calibrate
    try:
        cal = calibrate(ctx["robot"])
        return {"verdict": cal.verdict, "checks": [{k: c.get(k) for k in ("check", "status", "line")}
                                                   for c in cal.checks]}
    except PssimError as exc:
        return {"verdict": "FAIL", "checks": [], "error": str(exc)}


def _validate(ctx: dict) -> dict:
    """The validation with the avoidance layer on (what goes on the robots)."""
    ctx["say"](f"preflight: validate ({ctx['seeds']} seeds, avoidance layer on)")
    from evaluation.validate import validate
    try:
        rep = validate(ctx["decider"], ctx["robot"], n=ctx["n"], seeds=ctx["seeds"], steps=ctx["steps"],
                       out_dir=ctx["out"] / "validate", force=True, progress=ctx["progress"], short_run="extend",
                       workers=ctx["workers"], safety=SafetyConfig(enabled=True))
        pb = rep.get("runs", {}).get("pybullet", [])
        task = {"seeds": len(pb), "success_seeds": int(sum(bool(r.get("success")) for r in pb)),
                "arrived_fraction_mean": float(sum(float(r.get("arrived_fraction") or 0.0) for r in pb) / max(1, len(pb)))}
        return {"outcome": rep["outcome"], "summary": rep.get("summary", ""), "safety": rep["safety"], "task": task,
                "verdicts": [{k: v.get(k) for k in ("check", "label", "outcome", "line")} for v in rep["verdicts"]]}
    except PssimError as exc:
        return {"outcome": "FAIL", "verdicts": [], "error": str(exc)}


def _stress(ctx: dict) -> dict:
    """The stress suite with the layer on."""
    ctx["say"](f"preflight: stress suite {ctx['suite']!r}")
    from evaluation.stress import stress
    try:
        rep = stress(ctx["decider"], ctx["robot"], ctx["suite"],
                     seeds=min(ctx["seeds"], 3) if ctx["suite"] == "quick" else None, n=ctx["n"], steps=ctx["steps"],
                     out_dir=ctx["out"] / "stress", force=True, progress=ctx["progress"], workers=ctx["workers"],
                     safety=SafetyConfig(enabled=True))
        fails = {p["name"]: _level_shown(p) for p in rep.get("perturbations", [])}
        return {"summary": rep.get("summary", ""), "safety": rep["safety"]["line"], "fails_at": fails}
    except PssimError as exc:
        return {"summary": "", "error": str(exc)}


def _level_shown(p: dict) -> str | None:
    """The level a perturbation first fails at, as the stress report shows it (e.g. "8 periods"),
    None when it holds at every level."""
    at = p.get("curve", {}).get("fails_at")
    return None if at is None else str(p["shown"][at])


def _not_a_policy(ctx: dict) -> dict | None:
    from pssim.policy import Policy

    if isinstance(ctx["decider"], Policy):
        return None
    return {"skipped": "a controller, not a PS policy: there is no rule table to export or compile"}


def _export(ctx: dict) -> dict:
    skip = _not_a_policy(ctx)
    if skip is not None:
        return skip
    ctx["say"]("preflight: export")
    from pssim.export import export_policy

    paths = export_policy(ctx["decider"], "c", ctx["out"] / "firmware", force=True,
                          source=ctx["policy_path"] or "shipped default")
    return {"files": [str(p) for p in paths]}


def _firmware(ctx: dict) -> dict:
    """Firmware in the loop, shadowed: the C and the Python controller on the same observations
    and draws, one seed; the actions must agree step for step."""
    skip = _not_a_policy(ctx)
    if skip is not None:
        return skip
    ctx["say"]("preflight: firmware in the loop")
    from pssim.rollout import PSController, rollout
    from robots.firmware import FirmwareController, FirmwareError, ShadowController, compile_firmware
    from robots.safety import SafePyBulletWorld, robot_geometry
    from robots.spec import inspect_urdf, resolve_robot
    from robots.world import robot_scenario

    robot, policy, out = ctx["robot"], ctx["decider"], ctx["out"]
    try:
        spec = inspect_urdf(resolve_robot(robot), name=robot if "/" not in robot else None)
        geo = robot_geometry(SafetyConfig(enabled=True), spec)
        fw = compile_firmware(out / "firmware", geo, build_dir=out / "firmware" / "build")
        sc = robot_scenario(spec, n=min(ctx["n"], 10), steps=200)
        w = SafePyBulletWorld(sc, robot, safety=SafetyConfig(enabled=True))
        sh = ShadowController(PSController(policy), FirmwareController(fw, policy.k))
        rollout(w, sh, 200, 0)
        w.close()
        return {**sh.result(), "library": str(fw.path)}
    except FirmwareError as exc:
        return {"error": str(exc)}


def judge(res: dict) -> dict:
    """The verdict and its deciding findings (each: severity, section, text)."""
    found: list[tuple[int, str, str]] = []  # (severity 2 = blocks, 1 = limit, 0 = fine), section, text
    cal = res["calibrate"]
    if cal["verdict"] == "FAIL":
        bad = [c.get("line") or c.get("check") for c in cal["checks"] if c.get("status") == "FAIL"]
        found.append((2, "calibrate", "calibration fails: " + (cal.get("error") or "; ".join(map(str, bad[:2])))))
    elif cal["verdict"] == "WARN":
        found.append((1, "calibrate", "calibration warns"))
    else:
        found.append((0, "calibrate", "calibration passes"))
    val = res["validate"]
    task = val.get("task")
    if task and task.get("seeds"):  # the validation's checks compare the worlds; this is the task itself
        done, n = task["success_seeds"], task["seeds"]
        line = (f"the task: every robot reached the target in {done} of {n} seeds in PyBullet (on average "
                f"{task['arrived_fraction_mean']:.0%} of the robots)")
        found.append((1 if done < n else 0, "validate", line))
    for v in val.get("verdicts", []):
        lab = (v.get("label") or v.get("check") or "").lower()
        if "calibration" in lab:
            continue
        if v["outcome"] == "FAIL":
            sev = 2 if any(b in lab for b in BLOCKING) else 1
            found.append((sev, "validate", v["line"]))
        elif v["outcome"] == "INCONCLUSIVE":  # not decided at these seeds: not a clean bill either
            found.append((1, "validate", "undecided at these seeds (run more): " + v["line"]))
    if val.get("error"):
        found.append((2, "validate", f"validation failed to run: {val['error']}"))
    if not any(s == "validate" and sev > 0 for sev, s, _ in found):
        found.append((0, "validate", f"validation with the layer: {val.get('outcome')}"))
    st = res["stress"]
    if st.get("error"):
        found.append((1, "stress", f"stress suite did not run: {st['error']}"))
    else:
        fails = {k: v for k, v in (st.get("fails_at") or {}).items() if v is not None}
        if fails:
            found.append((1, "stress", "fails under stress: " + ", ".join(f"{k} at {v}" for k, v in list(fails.items())[:3])))
        else:
            found.append((0, "stress", "holds at every stress level"))
    fw = res["firmware"]
    if fw.get("skipped"):
        found.append((0, "firmware", f"firmware not applicable: {fw['skipped']}"))
    elif fw.get("error"):
        found.append((1, "firmware", f"firmware not checked: {fw['error']}"))
    elif fw.get("action_mismatches", 0) > 0:
        found.append((2, "firmware", f"firmware disagrees with Python: {fw['action_mismatches']} of {fw['decisions']} "
                                     f"actions differ (first at step {fw['first_mismatch']})"))
    else:
        found.append((0, "firmware", f"firmware agrees with Python on all {fw['decisions']} actions"))
    found.sort(key=lambda f: -f[0])
    worst = found[0][0]
    top = found[:3]
    if worst == 2:
        verdict = "not ready: " + "; ".join(t for s, _, t in top if s == 2)
    elif worst == 1:
        verdict = "ready with limits: " + "; ".join(t for s, _, t in top if s == 1)
    else:
        verdict = "ready"
    return {"verdict": verdict, "findings": [{"severity": ["fine", "limit", "blocks"][s], "section": sec, "text": t}
                                             for s, sec, t in top]}


def report_html(robot: str, policy: str | None, summary: dict, res: dict) -> str:
    e = html.escape
    parts = ["<!doctype html><meta charset=utf-8><title>pssim preflight</title>",
             "<style>body{font-family:sans-serif;max-width:60em;margin:2em auto}pre{white-space:pre-wrap}</style>",
             f"<h1>Preflight: {e(robot)}</h1><p>policy: {e(policy or 'shipped default')}</p>",
             f"<p style='font-size:1.4em'><b>{e(summary['verdict'])}</b></p><ol>"]
    for f in summary["findings"]:
        parts.append(f"<li>[{e(f['severity'])}] <a href='#{e(f['section'])}'>{e(f['section'])}</a>: {e(f['text'])}</li>")
    parts.append("</ol>")
    for name in STEPS:
        parts.append(f"<h2 id='{name}'>{name}</h2><pre>{e(json.dumps(res.get(name), indent=1, default=str))}</pre>")
    parts.append("<p><a href='validate/report.html'>the validation report</a> (when the validate step ran here)</p>")
    return "\n".join(parts) + "\n"


__all__ = ["preflight", "judge", "report_html", "PreflightError", "STEPS"]
