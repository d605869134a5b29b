"""One validation run, in either world: the job a worker process runs (plain data in and out).

:func:`run_job` is the seam the stress suite (:mod:`evaluation.stress`) shares: the same
rollout, monitors and navigation snapshot as ``pssim validate``.
"""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Any, Callable, Sequence

import numpy as np

from pssim.config import ActuationConfig, ArenaConfig, FaultConfig, PerceptionConfig, ScenarioConfig
from pssim.config.safety import SafetyConfig
from pssim.kinematic import KinematicWorld
from pssim.perception import make_perception
from pssim.policy import Policy
from pssim.rollout import rollout
from pssim.safety import SafeKinematicWorld, SafetyGeometry
from robots.monitors import DistanceMonitor, SpeedMonitor, summarize
from robots.physics import PhysicsConfig
from robots.world import PyBulletWorld

from .common import SERIES


class NavigationSnapshot:
    """Observer: the figures of ``monitors`` at the first arrival, i.e. over the navigation phase.

    After arrival robots crowd the target, so whole-run feasibility, turn, contact and stuck
    figures mostly describe the jam; this snapshot keeps the navigation phase apart.
    """

    def __init__(self, arrival_radius: float, monitors: Callable[[Any], Sequence]):
        self.r2 = arrival_radius ** 2
        self.monitors = monitors
        self.figures: dict | None = None

    def on_reset(self, world, obs) -> None:
        self.figures = None

    def on_step(self, world, obs, states, actions) -> None:
        if self.figures is None:
            d = obs.positions - obs.target[None, :]
            if np.any(d[:, 0] ** 2 + d[:, 1] ** 2 <= self.r2):
                self.figures = summarize(self.monitors(world), world.t)


class TurnRecorder:
    """A controller's decisions passed through, with the largest |turn| it commanded (degrees):
    a user's controller has no m x dtheta to say how far it asks robots to turn."""

    def __init__(self, inner):
        self.inner, self.m, self.k = inner, inner.m, int(getattr(inner, "k", 0) or 0)
        self.largest_turn_deg = 0.0

    def describe(self) -> dict:
        return self.inner.describe() if callable(getattr(self.inner, "describe", None)) else {}

    def decide(self, obs, act_rng, noise):
        turns, states, actions = self.inner.decide(obs, act_rng, noise)
        if len(turns):
            self.largest_turn_deg = max(self.largest_turn_deg, float(np.degrees(np.max(np.abs(turns)))))
        return turns, states, actions


def controller_fields(decider) -> dict:
    """What a job carries of the policy or controller: ``{"policy": dict}`` for a PS policy (the
    form every earlier job had), else ``{"controller": spec}``
    (:func:`evaluation.experiments.sweep.controller_spec`, rebuilt in the worker)."""
    if isinstance(decider, Policy):
        return {"policy": decider.to_dict()}
    from evaluation.experiments.sweep import controller_spec

    return {"controller": controller_spec(decider)}


def job_decider(job: dict):
    """The policy or controller of a job (:func:`controller_fields`'s inverse)."""
    if "controller" in job:
        from evaluation.experiments.sweep import build_controller

        return build_controller(job["controller"])
    return Policy.from_dict(job["policy"], source="policy")


def _world(job: dict, sc: ScenarioConfig, perception):
    """The job's world, its observers and its navigation snapshot; with ``job["safety"]`` (a
    :class:`pssim.safety.SafetyGeometry` dict) the worlds with the avoidance layer, and with
    ``job["firmware"]`` (a compiled library) the layer in C on the PyBullet robots."""
    arena = ArenaConfig.from_dict(job.get("arena", {}))
    # actuation and faults (docs/physics.md, section 17): the same draws in both worlds; the twin
    # turns its gain noise and radius bias into turn and speed errors with the robot's track
    actuation = ActuationConfig.from_dict(job.get("actuation", {}))
    faults = FaultConfig.from_dict(job.get("faults", {}))
    geo = SafetyGeometry.from_dict(job["safety"]) if job.get("safety") else None
    if job["kind"] == "kinematic":
        if geo is not None:
            world = SafeKinematicWorld(sc, geo, perception=perception, arena=arena, actuation=actuation,
                                       faults=faults, track_m=job.get("track_m"))
        else:
            world = KinematicWorld(sc, perception=perception, arena=arena, actuation=actuation, faults=faults,
                                   track_m=job.get("track_m"))
        twin_monitors = [DistanceMonitor(), SpeedMonitor()]
        return world, twin_monitors, NavigationSnapshot(sc.arrival_radius, lambda w: twin_monitors)
    robot = job["robot"]
    kw = dict(robot_overrides=robot["overrides"], perception=perception, arena=arena, actuation=actuation,
              faults=faults)
    physics = PhysicsConfig.from_dict(job["physics"])
    if geo is None:
        world = PyBulletWorld(sc, robot["path"], physics, **kw)
    else:
        from robots.safety import SafePyBulletWorld

        layer = None
        if job.get("firmware"):
            from robots.firmware import FirmwareLayer

            layer = FirmwareLayer(_firmware(job, geo), sc.dt)
        world = SafePyBulletWorld(sc, robot["path"], physics, safety=SafetyConfig(enabled=True), layer=layer,
                                  geometry=geo, **kw)
    return world, [], NavigationSnapshot(sc.arrival_radius, lambda w: w.monitors)


def _firmware(job: dict, geo: SafetyGeometry):
    """The compiled library of ``job["firmware"]`` loaded in this process (one per process)."""
    from robots.firmware import Firmware

    path = Path(job["firmware"])
    key = (str(path), json.dumps(job["safety"], sort_keys=True))
    if key not in _LOADED:
        _LOADED[key] = Firmware(path, geo, path.parent)
    return _LOADED[key]


_LOADED: dict = {}


def _layer_figures(world) -> dict:
    """How often the layer acted (share of robot-periods) and, in PyBullet, what its sensors cost."""
    layer = getattr(world, "layer", None)
    if layer is None or not hasattr(world, "geo"):
        return {}
    acted = int(getattr(layer, "acted", 0))
    return {"safety_acted_share": acted / max(1, world.t * world.n_agents)}


def run_job(job: dict, progress=None) -> dict:
    """One rollout in a worker (plain data in and out; each process has its own PyBullet client).

    ``job``: kind ("kinematic" or "pybullet"), seed, scenario, policy (or controller: a
    :func:`controller_fields` spec), robot ({path, overrides}), physics (dicts), steps, sigma_deg,
    and optionally perception, arena, actuation, faults (dicts), track_m, safety (a
    :class:`pssim.safety.SafetyGeometry` dict: the avoidance layer) and firmware (a compiled
    library's path: the PyBullet robots driven by the C policy and layer). ``progress(1)`` after every control step. Returns {kind, seed, summary, series
    ({name: per-step list} for :data:`SERIES`), arrival_step (per robot, -1: never), stopped
    (the robots a fault stopped)}.
    """
    kind, seed, steps, sigma_deg = job["kind"], job["seed"], job["steps"], job["sigma_deg"]
    sc = ScenarioConfig.from_dict(job["scenario"])
    pol = job_decider(job)
    perception = make_perception(PerceptionConfig.from_dict(job.get("perception", {})), int(getattr(pol, "k", 0) or 0))
    t0 = time.perf_counter()
    world, twin_monitors, snap = _world(job, sc, perception)
    decider = pol if isinstance(pol, Policy) else TurnRecorder(pol)
    if kind == "pybullet" and job.get("firmware"):
        # the C policy drives; the Python one decides alongside on the same observations and
        # draws, and every action where they differ is counted
        from pssim.rollout import PSController
        from robots.firmware import FirmwareController, ShadowController

        decider = ShadowController(FirmwareController(_firmware(job, SafetyGeometry.from_dict(job["safety"])), pol.k),
                                   PSController(pol))
    try:
        res = rollout(world, decider, steps, seed, sigma_deg=sigma_deg, progress=progress,
                      observers=[*twin_monitors, snap])
        summary = res.summary()
        if kind == "pybullet":
            summary.update(world.physics_summary())
            whole = world.physics_summary()
            summary["prepared_changes"] = list(world.prepared.changes)
        else:
            whole = summarize(twin_monitors, world.t)
            summary.update(whole)
            summary.update(_layer_figures(world))
        if isinstance(decider, TurnRecorder):
            summary["largest_turn_deg"] = decider.largest_turn_deg
        if hasattr(decider, "action_mismatches"):
            summary.update({f"firmware_{k}": v for k, v in decider.result().items()})
        nav = snap.figures if snap.figures is not None else whole
        summary.update({f"nav_{k}": val for k, val in nav.items()})
    finally:
        world.close()
    summary["wall_s"] = time.perf_counter() - t0
    flt = getattr(world, "faults", None)
    # per-robot arrival steps (-1: never) and the robots that stopped: the stress suite's
    # success among healthy robots (evaluation.stress)
    return {"kind": kind, "seed": seed, "summary": summary,
            "series": {k: getattr(res, k).tolist() for k in SERIES},
            "arrival_step": res.arrival_step.tolist(),
            "stopped": [] if flt is None else [int(i) for i in flt.stopped]}


__all__ = ["run_job", "NavigationSnapshot", "TurnRecorder", "controller_fields", "job_decider"]
