"""float32 against float64 training episodes, and against the C yardstick's ep64/ep32, alternating.

    d=$(sh $BENCH/build.sh)    # BENCH: the yardstick's folder, outside this repository (docs/speed.md)
    PYTHONPATH=. taskset -c 1 python benchmarks/bench_float32.py --yardstick $d --n 20 50 --alternations 5
    # --baseline DIR: also the float64 and float32 rates of the tree in DIR (its kNN built), alternating
    # --knn: the kNN alone instead, ns per agent-step (with --baseline: the other tree's float32 too)

Per alternation and N: the yardstick's ``ep64 N E S`` and ``ep32 N E S`` (subprocesses, same
core), then the project's training episode at precision float64 and float32 (paper agent,
``pssim.episode.train_episode``, each episode from H = 1 as the yardstick does, numba cache
warm), E episodes of S steps, best episode each. Rates are M agent-steps/s by the thread's CPU
time (steadier than wall clock on a shared machine; wall clock is printed beside it). The
summary gives the medians over alternations and the median of the per-alternation ratios.
"""

from __future__ import annotations

import argparse
import os
import re
import statistics
import subprocess
import sys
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


def knn_ns(n: int, steps: int, repeats: int = 3) -> dict[str, float]:
    """The brute-force kNN alone, ns per agent-step (best of ``repeats``, CPU time), replayed warm
    along one float64 training episode's positions (seed [1, 0, 0], from H = 1) as float64 and
    rounded to float32: {"float64": ..., "float32": ...}."""
    from pssim.fast.knn import knn_workspace, replay_brute

    ag, sc = AgentConfig(), ScenarioConfig(N=n, steps=steps)
    tp = train_episode(np.ones((9, ag.m)), ag, sc, np.random.SeedSequence([1, 0, 0]), trace=True).trace["positions"]
    best = {}
    for _ in range(repeats):
        for dt in (np.float64, np.float32):
            xs, ys = (np.ascontiguousarray(tp[:, :, c], dtype=dt) for c in (0, 1))
            nb, ws, no = np.zeros((n, ag.k), np.int64), knn_workspace(n, ag.k, dt)[0], np.zeros((1, 1))
            replay_brute(xs[:2], ys[:2], ag.k, nb, ws, no, False)
            c0 = time.thread_time()
            replay_brute(xs, ys, ag.k, nb, ws, no, False)
            ns = (time.thread_time() - c0) / xs.size * 1e9
            best[dt.__name__] = min(best.get(dt.__name__, float("inf")), ns)
    return best


def baseline_rate(tree: str, n: int, episodes: int, steps: int, precision: str) -> tuple[float, float]:
    """project_rate with pssim imported from another tree (a subprocess, same core)."""
    code = (f"import sys; sys.path[:0] = [{os.path.abspath(tree)!r}, {os.path.dirname(os.path.abspath(__file__))!r}]; "
            f"from bench_float32 import project_rate; print(*project_rate({n}, {episodes}, {steps}, {precision!r}))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.split()
    return float(out[-2]), float(out[-1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--yardstick", help="the folder build.sh printed (ep64, ep32); none: the project only")
    ap.add_argument("--n", type=int, nargs="+", default=[20, 50])
    ap.add_argument("--episodes", type=int, default=5)
    ap.add_argument("--steps", type=int, default=10000)
    ap.add_argument("--alternations", type=int, default=5)
    ap.add_argument("--baseline", help="another tree (with its kNN built): its float64 and float32 rates alternate too")
    ap.add_argument("--knn", action="store_true", help="only the kNN alone (float64, float32; and the baseline's), "
                    "ns per agent-step, alternating")
    a = ap.parse_args()
    if a.baseline and not os.path.isdir(os.path.join(a.baseline, "pssim")):
        ap.error(f"--baseline {a.baseline}: no pssim/ there")
    if a.knn:
        knn_only(a)
        return
    kinds = (["C f64", "C f32"] if a.yardstick else []) + ["float64", "float32"] + (["base f64", "base f32"] if a.baseline else [])
    rates = {(n, kd): [] for n in a.n for kd in kinds}
    for alt in range(a.alternations):
        for n in a.n:
            for kd in kinds:
                if kd.startswith("C"):
                    exe = f"{a.yardstick}/ep{'64' if kd == 'C f64' else '32'}"
                    cpu, wall = yardstick_rate(exe, n, a.episodes, a.steps)
                elif kd.startswith("base"):
                    cpu, wall = baseline_rate(a.baseline, n, a.episodes, a.steps, "float32" if kd == "base f32" else "float64")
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
        if a.baseline:
            line += f", float64/base f64 {ratio('float64', 'base f64'):.2f}, float32/base f32 {ratio('float32', 'base f32'):.2f}"
            if a.yardstick:
                line += (f", base f64/C f64 {ratio('base f64', 'C f64'):.2f}, "
                         f"base f32/C f32 {ratio('base f32', 'C f32'):.2f}")
        print(line)


def knn_only(a) -> None:
    here = os.path.dirname(os.path.abspath(__file__))
    for alt in range(a.alternations):
        for n in a.n:
            line = f"alternation {alt} N={n}: " + ", ".join(f"{kd} {v:.1f}" for kd, v in knn_ns(n, a.steps).items())
            if a.baseline:
                code = (f"import sys; sys.path[:0] = [{os.path.abspath(a.baseline)!r}, {here!r}]; "
                        f"from bench_float32 import knn_ns; print(knn_ns({n}, {a.steps})['float32'])")
                out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
                line += f", base float32 {float(out.split()[-1]):.1f}"
            print(line + " ns per agent-step (CPU time)", flush=True)


if __name__ == "__main__":
    main()
