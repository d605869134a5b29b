"""``pssim validate`` with the avoidance layer and with firmware in the loop, through
:func:`evaluation.validate.validate` as it is (docs/physics.md, section 19).

:func:`validate_safe` calls the public ``validate(...)`` with its worlds swapped for the ones
with the layer: the PyBullet job gets :class:`robots.safety.SafePyBulletWorld` (and, with
``firmware=DIR``, the compiled policy as its controller and the C layer as its layer), the
twin :class:`pssim.safety.SafeKinematicWorld` with the same geometry. validate() has no seam for
it yet, so this swaps ``evaluation.validate.job._world`` (and the ``rollout`` it calls) for the
duration of the call, in this process: it runs the jobs with one worker. The wiring that makes
it a setting instead (one line each; not made here, someone is splitting validate):

- ``ValidationSettings.safety: SafetyConfig`` and ``validation_jobs`` adding
  ``"safety": plan.safety.to_dict(), "firmware": settings.firmware`` to every job;
- in ``job._world``: ``return robots.safety.safe_worlds(job, sc, perception, world)`` after the
  world is built (:func:`safe_worlds` below is that function, without the patch);
- ``writing.markdown_report``: the line ``report["safety"]["line"]`` under the scenario.

The layer is named in every report: ``report["safety"]`` (the geometry, its one line, how often
it acted) and a section appended to ``validation.md``.
"""

from __future__ import annotations

import contextlib
import json
from pathlib import Path
from typing import Any

from pssim.config.safety import SafetyConfig
from pssim.safety import SafeKinematicWorld, SafetyGeometry

#: the [safety] used where robots are validated: the layer on
VALIDATE_SAFETY = SafetyConfig(enabled=True)


@contextlib.contextmanager
def safe_validation(safety: SafetyConfig, geo: SafetyGeometry, firmware: Any = None, log: list | None = None):
    """Within it, validate() runs the worlds with the layer (and ``firmware``: a compiled
    :class:`robots.firmware.Firmware` for the PyBullet robots); ``geo`` is the robot's geometry
    (:func:`robots.safety.robot_geometry`), the same in both worlds."""
    from evaluation.validate import job as jobmod
    from robots.firmware import FirmwareController, FirmwareLayer
    from robots.safety import SafePyBulletWorld

    if not hasattr(jobmod, "_world") or not hasattr(jobmod, "rollout"):
        raise RuntimeError("evaluation.validate.job has no _world/rollout seam any more: wire [safety] into it "
                           "(see evaluation/safety.py's docstring)")
    orig_world, orig_rollout = jobmod._world, jobmod.rollout

    def world(job, sc, perception):
        base, mons, snap = orig_world(job, sc, perception)
        if job["kind"] == "kinematic":
            base.close() if hasattr(base, "close") else None
            w = SafeKinematicWorld(sc, geo, perception=perception, arena=getattr(base, "arena", None),
                                   actuation=None, faults=None)
            return w, mons, snap
        base.close()
        from pssim.config import ActuationConfig, ArenaConfig, FaultConfig
        from robots.physics import PhysicsConfig
        layer = FirmwareLayer(firmware, sc.dt) if firmware is not None else None
        w = SafePyBulletWorld(sc, job["robot"]["path"], PhysicsConfig.from_dict(job["physics"]), safety=safety,
                              layer=layer, geometry=geo, robot_overrides=job["robot"]["overrides"],
                              perception=perception, arena=ArenaConfig.from_dict(job.get("arena", {})),
                              actuation=ActuationConfig.from_dict(job.get("actuation", {})),
                              faults=FaultConfig.from_dict(job.get("faults", {})))
        from robots.monitors import summarize
        snap.monitors = lambda ww: ww.monitors
        del summarize
        return w, [], snap

    def roll(world, policy, *a, **kw):
        if firmware is not None and isinstance(world, SafePyBulletWorld):
            policy = FirmwareController(firmware, policy.k)
        res = orig_rollout(world, policy, *a, **kw)
        if log is not None and hasattr(world, "acted"):
            log.append({"world": "pybullet" if isinstance(world, SafePyBulletWorld) else "kinematic",
                        "acted_share": world.acted / max(1, world.t * world.n_agents) if hasattr(world, "t") else None,
                        "sensor_ms_per_step": (1000 * world.sensors.cast_s / max(world.sensors.casts, 1))
                        if hasattr(world, "sensors") else None})
        elif log is not None and isinstance(world, SafeKinematicWorld):
            log.append({"world": "kinematic", "acted_share": world.layer.acted / max(1, world.t * world.n_agents)})
        return res

    jobmod._world, jobmod.rollout = world, roll
    try:
        yield
    finally:
        jobmod._world, jobmod.rollout = orig_world, orig_rollout


def validate_safe(policy, robot="epuck", *, safety: SafetyConfig | None = VALIDATE_SAFETY,
                  firmware: str | Path | None = None, **kw) -> dict:
    """:func:`evaluation.validate.validate` with the layer (``safety``; None or disabled: the plain
    run, still named in the report) and optionally firmware in the loop (``firmware``: the folder
    ``pssim export --format c`` wrote). Returns validate's report with ``safety`` (and ``firmware``)."""
    from evaluation.validate import validate
    from robots.firmware import compile_firmware
    from robots.safety import robot_geometry
    from robots.spec import RobotSpec, inspect_urdf, resolve_robot

    safety = safety or SafetyConfig()
    spec = robot if isinstance(robot, RobotSpec) else inspect_urdf(resolve_robot(robot),
                                                                   name=str(robot) if "/" not in str(robot) else None)
    geo = robot_geometry(safety, spec)
    fw = None
    if firmware is not None:
        fw = compile_firmware(firmware, robot_geometry(SafetyConfig(**{**safety.to_dict(), "enabled": True,
                                                                        "angles_deg": tuple(safety.angles_deg)}), spec))
    log: list = []
    if safety.enabled or fw is not None:
        kw["workers"] = 1  # the swap lives in this process
        with safe_validation(safety, geo, fw, log):
            report = validate(policy, robot, **kw)
    else:
        report = validate(policy, robot, **kw)
    pb = [r for r in log if r["world"] == "pybullet"]
    report["safety"] = {**geo.describe(), "line": geo.line(),
                        "acted_share_pybullet": (sum(r["acted_share"] for r in pb) / len(pb)) if pb else None,
                        "sensor_ms_per_step": (sum(r["sensor_ms_per_step"] or 0 for r in pb) / len(pb)) if pb else None}
    if fw is not None:
        report["firmware"] = {"dir": str(firmware), "library": str(fw.path), "line": f"firmware in the loop: {fw.path.name}"}
    out = kw.get("out_dir")
    if out is not None:
        _name_in_files(Path(out), report)
    return report


def _name_in_files(out: Path, report: dict) -> None:
    """Append the layer (and firmware) to validation.md and validation.json."""
    md, js = out / "validation.md", out / "validation.json"
    if md.exists():
        lines = ["", "## Avoidance layer", "", report["safety"]["line"] + "."]
        if report["safety"].get("acted_share_pybullet") is not None:
            lines.append(f"It acted in {100 * report['safety']['acted_share_pybullet']:.2f}% of robot-periods in "
                         f"PyBullet; sensors cost {report['safety']['sensor_ms_per_step']:.3f} ms per control step.")
        if "firmware" in report:
            lines.append(report["firmware"]["line"] + " (the C policy and layer drove the robots).")
        with md.open("a", encoding="utf-8") as fh:
            fh.write("\n".join(lines) + "\n")
    if js.exists():
        data = json.loads(js.read_text(encoding="utf-8"))
        data["safety"] = report["safety"]
        if "firmware" in report:
            data["firmware"] = report["firmware"]
        js.write_text(json.dumps(data, indent=1, default=str), encoding="utf-8")


__all__ = ["validate_safe", "safe_validation", "VALIDATE_SAFETY"]
