"""One validation run, in either world: the job a worker process runs (plain data in and out).

:func:`run_job` is the seam the stress suite (:mod:`evaluation.stress`) shares: the same
rollout, monitors and navigation snapshot as ``pssim validate``.
"""

from __future__ import annotations

import time
from typing import Any, Callable, Sequence

import numpy as np

from pssim.config import ActuationConfig, ArenaConfig, FaultConfig, PerceptionConfig, ScenarioConfig
from pssim.kinematic import KinematicWorld
from pssim.perception import make_perception
from pssim.policy import Policy
from pssim.rollout import rollout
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


def _world(job: dict, sc: ScenarioConfig, perception):
    """The job's world, its observers and its navigation snapshot."""
    arena = ArenaConfig.from_dict(job.get("arena", {}))
    # actuation and faults (docs/physics.md, section 17): the same draws in both worlds; the twin
    # turns its gain noise and radius bias into turn and speed errors with the robot's track
    actuation = ActuationConfig.from_dict(job.get("actuation", {}))
    faults = FaultConfig.from_dict(job.get("faults", {}))
    if job["kind"] == "kinematic":
        world = KinematicWorld(sc, perception=perception, arena=arena, actuation=actuation, faults=faults,
                               track_m=job.get("track_m"))
        twin_monitors = [DistanceMonitor(), SpeedMonitor()]
        return world, twin_monitors, NavigationSnapshot(sc.arrival_radius, lambda w: twin_monitors)
    robot = job["robot"]
    world = PyBulletWorld(sc, robot["path"], PhysicsConfig.from_dict(job["physics"]),
                          robot_overrides=robot["overrides"], perception=perception, arena=arena,
                          actuation=actuation, faults=faults)
    return world, [], NavigationSnapshot(sc.arrival_radius, lambda w: w.monitors)


def run_job(job: dict, progress=None) -> dict:
    """One rollout in a worker (plain data in and out; each process has its own PyBullet client).

    ``job``: kind ("kinematic" or "pybullet"), seed, scenario, policy, robot ({path, overrides}),
    physics (dicts), steps, sigma_deg, and optionally perception, arena, actuation, faults (dicts)
    and track_m. ``progress(1)`` after every control step. Returns {kind, seed, summary, series
    ({name: per-step list} for :data:`SERIES`), arrival_step (per robot, -1: never), stopped
    (the robots a fault stopped)}.
    """
    kind, seed, steps, sigma_deg = job["kind"], job["seed"], job["steps"], job["sigma_deg"]
    sc = ScenarioConfig.from_dict(job["scenario"])
    pol = Policy.from_dict(job["policy"], source="policy")
    perception = make_perception(PerceptionConfig.from_dict(job.get("perception", {})), pol.k)
    t0 = time.perf_counter()
    world, twin_monitors, snap = _world(job, sc, perception)
    try:
        res = rollout(world, pol, steps, seed, sigma_deg=sigma_deg, progress=progress,
                      observers=[*twin_monitors, snap])
        summary = res.summary()
        if kind == "pybullet":
            summary.update(world.physics_summary())
            whole = world.physics_summary()
            summary["prepared_changes"] = list(world.prepared.changes)
        else:
            whole = summarize(twin_monitors, world.t)
            summary.update(whole)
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


__all__ = ["run_job", "NavigationSnapshot"]
