"""float32 against float64 training episodes, and against the C yardstick's ep64/ep32, alternating.

    d=$(sh ../shared/bench/build.sh)
    PYTHONPATH=. taskset -c 1 python benchmarks/bench_float32.py --yardstick $d --n 20 50 --alternations 5

Per alternation and N: the yardstick's ``ep64 N E S`` and ``ep32 N E S`` (subprocesses, same
core), then the project's training episode at precision float64 and float32 (paper agent,
``pssim.episode.train_episode``, each episode from H = 1 as the yardstick does, numba cache
warm), E episodes of S steps, best episode each. Rates are M agent-steps/s by the thread's CPU
time (steadier than wall clock on a shared machine; wall clock is printed beside it). The
summary gives the medians over alternations and the median of the per-alternation ratios.
"""

from __future__ import annotations

import argparse
import re
import statistics
import subprocess
import time

import numpy as np

from pssim.config import AgentConfig, ScenarioConfig
from pssim.episode import train_episode


def project_rate(n: int, episodes: int, steps: int, precision: str) -> tuple[float, float]:
    """(best CPU-time, best wall-clock) M agent-steps/s of ``episodes`` training episodes."""
    ag, sc = AgentConfig(precision=precision), ScenarioConfig(N=n, steps=steps)
    train_episode(np.ones((9, ag.m)), ag, sc, 0, steps=50)  # compile / load the numba cache
    cpu, wall = float("inf"), float("inf")
    for ep in range(episodes):
        H = np.ones((9, ag.m))
        w0, c0 = time.perf_counter(), time.thread_time()
        train_episode(H, ag, sc, np.random.SeedSequence([1, 0, ep]))
        w1, c1 = time.perf_counter(), time.thread_time()
        cpu, wall = min(cpu, c1 - c0), min(wall, w1 - w0)
    return n * steps / cpu / 1e6, n * steps / wall / 1e6


def yardstick_rate(exe: str, n: int, episodes: int, steps: int) -> tuple[float, float]:
    """(best CPU-time, best wall-clock) M agent-steps/s from the C driver's summary line."""
    out = subprocess.run([exe, str(n), str(episodes), str(steps)], capture_output=True, text=True, check=True).stdout
    m = re.search(r"best ([\d.]+) M agent-steps/s.*by CPU time: best ([\d.]+) M", out)
    if m is None:
        raise SystemExit(f"bench_float32: unexpected output from {exe}: {out[-200:]!r}")
    return float(m.group(2)), float(m.group(1))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--yardstick", help="the folder build.sh printed (ep64, ep32); none: the project only")
    ap.add_argument("--n", type=int, nargs="+", default=[20, 50])
    ap.add_argument("--episodes", type=int, default=5)
    ap.add_argument("--steps", type=int, default=10000)
    ap.add_argument("--alternations", type=int, default=5)
    a = ap.parse_args()
    kinds = (["C f64", "C f32"] if a.yardstick else []) + ["float64", "float32"]
    rates = {(n, kd): [] for n in a.n for kd in kinds}
    for alt in range(a.alternations):
        for n in a.n:
            for kd in kinds:
                if kd.startswith("C"):
                    exe = f"{a.yardstick}/ep{'64' if kd == 'C f64' else '32'}"
                    cpu, wall = yardstick_rate(exe, n, a.episodes, a.steps)
                else:
                    cpu, wall = project_rate(n, a.episodes, a.steps, kd)
                rates[(n, kd)].append(cpu)
                print(f"alternation {alt} N={n} {kd}: {cpu:.2f} M/s by CPU time ({wall:.2f} wall)", flush=True)
    print(f"\nmedians over {a.alternations} alternations, M agent-steps/s by CPU time:")
    for n in a.n:
        med = {kd: statistics.median(rates[(n, kd)]) for kd in kinds}
        line = f"N={n}: " + ", ".join(f"{kd} {v:.2f}" for kd, v in med.items())

        def ratio(x: str, y: str) -> float:
            return statistics.median(p / q for p, q in zip(rates[(n, x)], rates[(n, y)]))

        line += f"; float32/float64 {ratio('float32', 'float64'):.2f}"
        if a.yardstick:
            line += f", float64/C f64 {ratio('float64', 'C f64'):.2f}, float32/C f32 {ratio('float32', 'C f32'):.2f}"
        print(line)


if __name__ == "__main__":
    main()
