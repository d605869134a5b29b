"""PyBullet world throughput (a benchmark, not a test).

    python benchmarks/bench_pybullet.py [--sizes 20 50 200] [--periods 40] [--parallel-seeds 2]

1. Microseconds per robot-step (one robot for one 240 Hz physics step) for N e-pucks, and the
   overhead that our control, percept and metrics add over bare ``stepSimulation`` in the same
   scene, measured in the same run: full control periods (percept, policy, wheel commands,
   physics, pose read-out, the world's monitors: contacts, tipped/stuck robots, wheel
   saturation (``--no-monitors``: a world without them), and rollout's per-step metrics:
   path length, polarization, elongation, centroid distance, arrivals)
   alternate one by one with bare periods (one stepSimulation of a whole period, the wheels
   keep their last command); the medians of the per-period times are compared. Goal: <= 5%.
2. Real-time factor of the full loop (simulated seconds per wall second) at N = 50, one core.
   Goal: >= 3x.
3. Two processes each running a short validation seed versus one process running them one after
   the other: throughput ratio. Goal: >= 1.8x (needs two free cores).
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from pssim.policy import Policy, target_seeking_H
from pssim.rollout import PSController, _Measure, rollout
from robots._pb import pb
from robots.spec import load_robot
from robots.world import PyBulletWorld, robot_scenario


def target_seeker() -> Policy:
    """Turn 5 degrees towards the target; when it is ahead, follow the neighbours."""
    return Policy(target_seeking_H(15, turn=1, follow_neighbours_when_ahead=True),
                  provenance={"source": "hand-set target seeker"})


def bench_size(n: int, periods: int, blocks: int = 5, monitors: bool = True) -> dict:
    spec = load_robot("epuck")
    sc = robot_scenario(spec, n, steps=periods * blocks * 2)
    world = PyBulletWorld(sc, "epuck") if monitors else PyBulletWorld(sc, "epuck", monitors=())
    ctrl = PSController(target_seeker())
    rng = np.random.default_rng(0)
    obs = world.reset(0)
    for _ in range(5):  # get the wheels going
        world.apply_turns(np.zeros(n))
        obs = world.step()
    full, bare, full_cpu, bare_cpu = [], [], [], []
    meas = _Measure(periods * blocks, n, sc.arrival_radius)  # what rollout() measures every step
    prev_c = meas(0, obs, None)
    clock, cpu = time.perf_counter, time.thread_time
    # alternate one full period and one bare period, so that load from other processes hits
    # both alike; compare the medians of the per-period times. The thread's CPU time beside
    # the wall time: on a shared core it leaves out the time other processes held the core.
    for i in range(1, periods * blocks + 1):
        c0, t0 = cpu(), clock()
        turns, _, _ = ctrl.decide(obs, rng, None)
        world.apply_turns(turns)
        new = world.step()
        prev_c = meas(i, new, prev_c, obs.positions)
        obs = new
        c1, t1 = cpu(), clock()
        pb.stepSimulation(physicsClientId=world.client)
        c2, t2 = cpu(), clock()
        full.append(t1 - t0)
        bare.append(t2 - t1)
        full_cpu.append(c1 - c0)
        bare_cpu.append(c2 - c1)
    world.close()
    robot_steps = n * world.substeps
    f, b = float(np.median(full)), float(np.median(bare))
    fc, bc = float(np.median(full_cpu)), float(np.median(bare_cpu))
    return {"n": n, "monitors": monitors, "periods_per_block": periods, "blocks": blocks,
            "physics_hz": round(1 / world.physics.timestep),
            "us_per_robot_step_full": 1e6 * f / robot_steps, "us_per_robot_step_bare": 1e6 * b / robot_steps,
            "overhead_pct": 100 * (f - b) / b, "real_time_factor_full": sc.dt / f,
            "real_time_factor_full_mean": sc.dt / float(np.mean(full)),
            "overhead_pct_cpu": 100 * (fc - bc) / bc, "real_time_factor_full_cpu": sc.dt / fc}


def _one_seed(args) -> float:
    n, steps, seed = args
    spec = load_robot("epuck")
    sc = robot_scenario(spec, n, steps=steps)
    t0 = time.perf_counter()
    with PyBulletWorld(sc, "epuck") as w:
        rollout(w, target_seeker(), steps, seed)
    return time.perf_counter() - t0


def bench_parallel(n: int, steps: int, procs: int) -> dict:
    jobs = [(n, steps, s) for s in range(procs)]
    t0 = time.perf_counter()
    for j in jobs:
        _one_seed(j)
    serial = time.perf_counter() - t0
    ctx = mp.get_context("fork")
    t0 = time.perf_counter()
    with ctx.Pool(procs) as pool:
        pool.map(_one_seed, jobs)
    parallel = time.perf_counter() - t0
    return {"n": n, "steps": steps, "processes": procs, "serial_s": serial, "parallel_s": parallel,
            "throughput_ratio": serial / parallel, "cpus": os.cpu_count()}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="*", default=[20, 50, 200])
    ap.add_argument("--periods", type=int, default=40, help="control periods per timed block")
    ap.add_argument("--parallel-seeds", type=int, default=2, help="processes for the parallel test (0 = skip)")
    ap.add_argument("--parallel-n", type=int, default=20)
    ap.add_argument("--parallel-steps", type=int, default=200)
    ap.add_argument("--no-monitors", action="store_true", help="time a world without its monitors")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    results = {"sizes": [], "parallel": None}
    for n in args.sizes:
        periods = max(8, args.periods * 50 // max(n, 50))
        r = bench_size(n, periods, monitors=not args.no_monitors)
        results["sizes"].append(r)
        if not args.json:
            print(f"N={n:4d}: {r['us_per_robot_step_full']:6.1f} us/robot-step full, {r['us_per_robot_step_bare']:6.1f} "
                  f"bare stepSimulation, overhead {r['overhead_pct']:+5.1f}%, real-time factor "
                  f"{r['real_time_factor_full']:5.2f}x; thread CPU time: overhead {r['overhead_pct_cpu']:+5.1f}%, "
                  f"real-time factor {r['real_time_factor_full_cpu']:5.2f}x (median of {periods * r['blocks']} periods each"
                  f"{'' if r['monitors'] else ', no monitors'})", flush=True)
    if args.parallel_seeds > 1:
        r = bench_parallel(args.parallel_n, args.parallel_steps, args.parallel_seeds)
        results["parallel"] = r
        if not args.json:
            print(f"{r['processes']} processes x 1 seed (N={r['n']}, {r['steps']} steps): serial {r['serial_s']:.2f} s, "
                  f"parallel {r['parallel_s']:.2f} s, throughput x{r['throughput_ratio']:.2f} ({r['cpus']} CPUs)")
    if args.json:
        print(json.dumps(results))
    return 0


if __name__ == "__main__":
    sys.exit(main())
