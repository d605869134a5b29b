"""``pssim bench``: throughput of the fused kernels against a plain per-agent Python reference.

:func:`run_bench` returns a JSON-serialisable dict (the CLI prints it):

- ``training`` / ``frozen``: agent-steps per second of the fused kernel at N = 20 and 50,
  m = 15, paper defaults otherwise (one core, float64, the whole episode: navigation and
  circling the target);
- ``reference``: the same figure for a plain Python/numpy implementation in the style of
  the public PS agent (one Python object per agent, ``deliberate_and_learn`` per agent-step),
  measured on a short run in the same process, and the ratio kernel / reference;
- ``scaling``: frozen-H agent-steps per second at N = 100, 1000, 10,000 with the grid
  (and brute force at 100 and 1000), at the paper's start density;
- ``memory``: peak resident memory of a fresh process that runs one N = 50 training
  episode, and the tracemalloc peak of the episode itself;
- ``protocol``: the full paper protocol (30 runs x 5000 episodes x 10,000 steps at N = 50)
  on 2 cores, extrapolated from the measured N = 50 training rate.

Timings are the best of a few repetitions (the machine may be shared); compare figures only
within one run. ``quick=True`` uses short episodes and finishes in well under 30 s once the
kernels are compiled (the first use compiles them, a few seconds, cached on disk).
"""

from __future__ import annotations

import math
import os
import platform
import subprocess
import sys
import time
import tracemalloc

import numpy as np

from . import kernels as K
from .config import AgentConfig, ScenarioConfig

PAPER_RUNS, PAPER_EPISODES, PAPER_STEPS, PAPER_N = 30, 5000, 10_000, 50


def _best_time(fn, reps: int) -> float:
    best = math.inf
    for _ in range(reps):
        t = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t)
    return best


# -- the plain reference ---------------------------------------------------------------------
class PlainPSAgent:
    """A PS agent in the style of the public reference implementation: one Python object per
    agent with its own glow, ``deliberate_and_learn(percept, reward)`` per step. The H-matrix
    object is shared by all agents (the paper's one-H setting), so every agent applies its own
    update in turn; the arithmetic per agent-step is the same as the kernel's."""

    def __init__(self, H: np.ndarray, eta: float, gamma: float, h_min: float, rng: np.random.Generator):
        self.H = H
        self.eta = eta
        self.gamma = gamma
        self.h_min = h_min
        self.g = np.zeros_like(H)
        self.rng = rng
        self.m = H.shape[1]

    def deliberate_and_learn(self, percept: int, reward: float | None) -> int:
        if reward is not None:
            self.H += -self.gamma * (self.H - 1.0) + reward * self.g
            np.maximum(self.H, self.h_min, out=self.H)
        self.g *= 1.0 - self.eta
        p = self.H[percept] / self.H[percept].sum()
        a = int(self.rng.choice(self.m, p=p))
        self.g[percept, a] += 1.0
        return a


def plain_reference_rate(N: int, steps: int, agent: AgentConfig | None = None, seed: int = 0) -> float:
    """Agent-steps per second of the plain per-agent Python loop (learning on)."""
    ag = agent or AgentConfig()
    rng = np.random.default_rng(seed)
    sc = ScenarioConfig(N=N)
    from .world import initial_state

    pos, head = initial_state(sc, rng)
    H = np.ones((9, ag.m))
    agents = [PlainPSAgent(H, ag.eta, ag.gamma, ag.h_min, rng) for _ in range(N)]
    turns = np.radians((np.arange(ag.m) - (ag.m - 1) / 2) * ag.dtheta_deg)
    cos_th = math.cos(ag.theta_th_rad)
    tgt = np.array(sc.target)
    rewards = [None] * N

    def side(h, r):
        norm = math.hypot(r[0], r[1])
        d = h[0] * r[0] + h[1] * r[1]
        if norm == 0 or d >= cos_th * norm:
            return 1
        return 2 if h[0] * r[1] - h[1] * r[0] > 0 else 0

    t0 = time.perf_counter()
    for _ in range(steps):
        new_pos = pos.copy()
        new_head = head.copy()
        for i, agent_i in enumerate(agents):
            d2 = np.sum((pos - pos[i]) ** 2, axis=1)
            d2[i] = np.inf
            nb = np.sort(np.argsort(d2, kind="stable")[:ag.k])
            u = head[nb].sum(axis=0)
            s = 3 * side(head[i], u) + side(head[i], tgt - pos[i])
            a = agent_i.deliberate_and_learn(s, rewards[i])
            c, sn = math.cos(turns[a]), math.sin(turns[a])
            h = np.array([c * head[i, 0] - sn * head[i, 1], sn * head[i, 0] + c * head[i, 1]])
            new_head[i] = h
            new_pos[i] = pos[i] + sc.v * sc.dt * h
            d_prev = math.hypot(*(tgt - pos[i]))
            w = tgt - new_pos[i]
            d_now = math.hypot(*w)
            o = (h @ w) / d_now if d_now else 0.0
            rewards[i] = ag.w_d * (d_prev - d_now) / (sc.v * sc.dt) + ag.w_o * o
        pos, head = new_pos, new_head
    return N * steps / (time.perf_counter() - t0)


# -- kernel figures --------------------------------------------------------------------------
def kernel_rates(N: int, steps: int, reps: int, agent: AgentConfig | None = None) -> dict:
    """Training and frozen agent-steps/s of the fused kernel at N (episodes of ``steps``)."""
    ag = agent or AgentConfig()
    sc = ScenarioConfig(N=N, steps=steps)
    H = np.ones((9, ag.m))
    K.train_episode(H.copy(), ag, sc, np.random.SeedSequence(0), steps=min(steps, 50))  # compile
    Hs = []

    def train():
        Ht = np.ones((9, ag.m))
        K.train_episode(Ht, ag, sc, np.random.SeedSequence([1, 0, len(Hs)]))
        Hs.append(Ht)

    t_train = _best_time(train, reps)
    Hl = Hs[-1]
    t_eval = _best_time(lambda: K.evaluate_episode(Hl, ag, sc, np.random.SeedSequence(2)), reps)
    return {"N": N, "steps": steps, "train_agent_steps_per_s": N * steps / t_train,
            "frozen_agent_steps_per_s": N * steps / t_eval, "frozen_policy": "learned in one episode"}


def load_kernel_module(path: str, name: str = "pssim.kernels_baseline"):
    """Import another copy of the kernels (e.g. an older ``kernels.py``) as ``name``, a module
    of the pssim package so that its relative imports work; its numba cache sits beside it."""
    import importlib.util

    spec = importlib.util.spec_from_file_location(name, path)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[name] = mod
    spec.loader.exec_module(mod)
    return mod


def compare_kernels(baseline, N: int, steps: int, reps: int, agent: AgentConfig | None = None) -> dict:
    """Training and frozen agent-steps/s of this kernel and of ``baseline`` (a kernels module),
    timed alternately in one process on the same episodes.

    H is first trained for one episode from H = 1 (so the agents arrive and bunch around the
    target), then each repetition times one further training episode and one frozen episode
    from that H with each kernel; best of ``reps``. Also checks that both give the same H.
    """
    ag = agent or AgentConfig()
    sc = ScenarioConfig(N=N, steps=steps)
    for mod in (K, baseline):
        mod.train_episode(np.ones((9, ag.m)), ag, sc, np.random.SeedSequence(0), steps=min(steps, 50))
    H0 = np.ones((9, ag.m))
    K.train_episode(H0, ag, sc, np.random.SeedSequence([1, 0, 0]))
    best = {name: [math.inf, math.inf] for name in ("kernel", "baseline")}
    same_h = True
    for r in range(reps):
        hs = []
        for name, mod in (("kernel", K), ("baseline", baseline)):
            H = H0.copy()
            t = time.perf_counter()
            mod.train_episode(H, ag, sc, np.random.SeedSequence([1, 0, 1 + r]))
            best[name][0] = min(best[name][0], time.perf_counter() - t)
            hs.append(H)
            t = time.perf_counter()
            mod.evaluate_episode(H0, ag, sc, np.random.SeedSequence(2 + r))
            best[name][1] = min(best[name][1], time.perf_counter() - t)
        same_h = same_h and bool(np.array_equal(hs[0], hs[1]))
    rate = {name: (N * steps / b[0], N * steps / b[1]) for name, b in best.items()}
    return {"N": N, "steps": steps,
            "train_agent_steps_per_s": rate["kernel"][0], "baseline_train_agent_steps_per_s": rate["baseline"][0],
            "train_ratio": rate["kernel"][0] / rate["baseline"][0],
            "frozen_agent_steps_per_s": rate["kernel"][1], "baseline_frozen_agent_steps_per_s": rate["baseline"][1],
            "frozen_ratio": rate["kernel"][1] / rate["baseline"][1], "same_H": same_h}


def scaling_rates(sizes, steps_for, reps: int, brute_up_to: int = 1000) -> list[dict]:
    """Frozen-H agent-steps/s for large N with the grid (and brute force up to brute_up_to)."""
    ag = AgentConfig()
    out = []
    H = np.random.default_rng(0).uniform(0.5, 2.0, (9, ag.m))
    for N in sizes:
        steps = steps_for(N)
        sc = ScenarioConfig(N=N, R0=300.0 * math.sqrt(N / PAPER_N), steps=steps)
        row = {"N": N, "steps": steps, "R0": sc.R0}
        for method in ("grid", "brute"):
            if method == "brute" and N > brute_up_to:
                continue
            K.evaluate_episode(H, ag, sc, np.random.SeedSequence(0), steps=2, knn_method=method)
            t = _best_time(lambda: K.evaluate_episode(H, ag, sc, np.random.SeedSequence(3),
                                                       knn_method=method), reps)
            row[f"{method}_agent_steps_per_s"] = N * steps / t
            row[f"{method}_steps_per_s"] = steps / t
        out.append(row)
    return out


_MEM_SCRIPT = """
import resource, sys, numpy as np
from pssim import kernels as K
from pssim.config import AgentConfig, ScenarioConfig
before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
K.train_episode(np.ones((9, 15)), AgentConfig(), ScenarioConfig(N=50, steps=int(sys.argv[1])), np.random.SeedSequence(0))
after = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
sys.stdout.write(str(before) + " " + str(after))
"""


def memory_figures(steps: int) -> dict:
    """Peak RSS of a fresh process running one N=50 training episode, and tracemalloc peak."""
    out: dict = {"N": 50, "steps": steps}
    try:
        res = subprocess.run([sys.executable, "-c", _MEM_SCRIPT, str(steps)], capture_output=True, text=True,
                             timeout=120, env={**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)})
        before, after = (int(x) for x in res.stdout.split())
        out["peak_rss_mib_process"] = after / 1024.0
        out["rss_mib_after_imports"] = before / 1024.0
    except Exception as exc:  # pragma: no cover - environment dependent
        out["peak_rss_error"] = str(exc)
    tracemalloc.start()
    K.train_episode(np.ones((9, 15)), AgentConfig(), ScenarioConfig(N=50, steps=steps), np.random.SeedSequence(0))
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    out["tracemalloc_peak_mib_episode"] = peak / 2 ** 20
    return out


def run_bench(quick: bool = False, baseline: str | None = None) -> dict:
    """Measure everything listed in the module docstring; ``quick`` keeps it under ~30 s.

    ``baseline``: path of another ``kernels.py`` to time against this one in the same run
    (:func:`compare_kernels`, result key ``baseline``).
    """
    t_start = time.perf_counter()
    K.warmup()
    steps = 2000 if quick else PAPER_STEPS
    reps = 1 if quick else 3
    result: dict = {
        "quick": quick,
        "machine": {"python": platform.python_version(), "numpy": np.__version__,
                    "processor": platform.processor() or platform.machine(), "cpu_count": os.cpu_count()},
        "note": "one core, float64; best of repetitions; compare figures only within one run",
    }
    kern = [kernel_rates(N, steps, reps) for N in (20, 50)]
    result["kernel"] = kern
    if baseline:
        base_mod = load_kernel_module(baseline)
        base_mod.warmup()
        result["baseline"] = {"path": baseline,
                              "rows": [compare_kernels(base_mod, N, steps, reps + 2) for N in (20, 50)]}
    ref_steps = 20 if quick else 100
    ref = {N: plain_reference_rate(N, ref_steps) for N in (20, 50)}
    result["reference"] = [
        {"N": N, "steps": ref_steps, "agent_steps_per_s": ref[N],
         "kernel_train_over_reference": kr["train_agent_steps_per_s"] / ref[N]}
        for N, kr in zip((20, 50), kern)
    ]
    if quick:
        sizes, sf = (100, 1000, 10_000), (lambda N: {100: 200, 1000: 20, 10_000: 5}[N])
    else:
        sizes, sf = (100, 1000, 10_000), (lambda N: {100: 2000, 1000: 200, 10_000: 50}[N])
    result["scaling"] = scaling_rates(sizes, sf, reps)
    result["memory"] = memory_figures(500 if quick else PAPER_STEPS)
    rate50 = kern[1]["train_agent_steps_per_s"]
    total = PAPER_RUNS * PAPER_EPISODES * PAPER_STEPS * PAPER_N
    wall = total / (2 * rate50)
    result["protocol"] = {
        "runs": PAPER_RUNS, "episodes": PAPER_EPISODES, "steps": PAPER_STEPS, "N": PAPER_N, "cores": 2,
        "agent_steps": total, "extrapolated_wall_hours": wall / 3600.0,
        "note": "extrapolated from the measured N=50 training rate, runs spread over 2 cores",
    }
    result["bench_seconds"] = time.perf_counter() - t_start
    return result


def format_bench(res: dict) -> str:
    """The bench result as a readable table (the CLI prints this; ``--json`` prints the dict)."""
    lines = [f"pssim bench ({'quick' if res['quick'] else 'full'}; {res['note']})", "",
             "agent-steps/s, m = 15, paper scenario (episodes include circling the target)",
             f"{'':28s}{'N=20':>14s}{'N=50':>14s}"]
    k20, k50 = res["kernel"]
    r20, r50 = res["reference"]
    lines.append(f"{'kernel, learning':28s}{k20['train_agent_steps_per_s']:14,.0f}{k50['train_agent_steps_per_s']:14,.0f}")
    lines.append(f"{'kernel, frozen H':28s}{k20['frozen_agent_steps_per_s']:14,.0f}{k50['frozen_agent_steps_per_s']:14,.0f}")
    lines.append(f"{'plain reference, learning':28s}{r20['agent_steps_per_s']:14,.0f}{r50['agent_steps_per_s']:14,.0f}")
    lines.append(f"{'kernel / reference':28s}{r20['kernel_train_over_reference']:14.0f}{r50['kernel_train_over_reference']:14.0f}")
    if "baseline" in res:
        lines += ["", f"against {res['baseline']['path']} (same run, alternating, H trained one episode first)"]
        for row in res["baseline"]["rows"]:
            lines.append(f"  N={row['N']:<3d} training {row['train_agent_steps_per_s']:12,.0f} vs "
                         f"{row['baseline_train_agent_steps_per_s']:12,.0f}  x{row['train_ratio']:.2f}   frozen "
                         f"{row['frozen_agent_steps_per_s']:12,.0f} vs {row['baseline_frozen_agent_steps_per_s']:12,.0f}"
                         f"  x{row['frozen_ratio']:.2f}   same H: {row['same_H']}")
    lines += ["", "frozen H at large N (agent-steps/s; grid index vs brute force)"]
    for row in res["scaling"]:
        b = row.get("brute_agent_steps_per_s")
        lines.append(f"  N={row['N']:<7d} grid {row['grid_agent_steps_per_s']:12,.0f}   "
                     f"steps/s {row['grid_steps_per_s']:10,.1f}" + (f"   brute {b:12,.0f}" if b else ""))
    mem = res["memory"]
    if "peak_rss_mib_process" in mem:
        lines += ["", f"memory: one N=50 training episode peaks at {mem['peak_rss_mib_process']:.0f} MiB resident "
                      f"({mem['rss_mib_after_imports']:.0f} MiB after imports)"]
    pr = res["protocol"]
    lines.append(f"paper protocol ({pr['runs']} runs x {pr['episodes']} episodes x {pr['steps']} steps, N={pr['N']}) "
                 f"on {pr['cores']} cores: {pr['extrapolated_wall_hours']:.2f} h (extrapolated)")
    lines.append(f"bench took {res['bench_seconds']:.0f} s")
    return "\n".join(lines)


def main(argv=None) -> int:
    """``python -m pssim.bench [--quick] [--baseline F] [--json]`` is ``pssim bench``."""
    from .cli import main as cli_main

    return cli_main(["bench", *(sys.argv[1:] if argv is None else argv)])


if __name__ == "__main__":
    sys.exit(main())
