"""``pssim bench``: throughput of the fast path (:mod:`pssim.fast`) against the reference model.

:func:`run_bench` returns a JSON-serialisable dict (the CLI prints it):

- ``training`` / ``frozen``: agent-steps per second of the fused kernel at N = 20 and 50,
  m = 15, paper defaults otherwise (one core, float64, the whole episode: navigation and
  circling the target);
- ``knn_paths``: the compiled kNN's paths (AVX2 across agents, AVX2 per agent) alternating in
  one process: the kNN alone on a recorded training episode and whole training episodes
  (:func:`knn_path_rates`);
- ``env``: the PettingZoo env at N = 1000 with the shipped policy acting, against the
  World-interface rollout on the same seeds (:func:`env_rates`; needs the ``rl`` extra, else
  left out);
- ``reference``: the same figure for the reference model (:func:`pssim.model.run_episode`,
  numpy vectorised over agents, through the point-agent World), measured on a short run in
  the same process, and the ratio fast path / reference;
- ``baseline`` (with ``--baseline TREE``): this tree against another checkout, alternating
  in fresh processes on the same episodes;
- ``evaluate_path``: frozen rollouts as ``pssim evaluate`` runs them (:func:`pssim.rollout.rollout`
  with its metrics every step and positions every 10 steps: the fused rollout) against the
  kernel's frozen episode (:func:`pssim.episode.evaluate_episode`) and the World interface
  (``path="world"``), at N = 20 and 50 with the shipped policy, alternating on the same seeds
  in the same process; medians, and the median of the per-seed ratios to the kernel;
- ``scaling``: frozen-H agent-steps per second at N = 100, 1000, 10,000 with the grid
  (and brute force at 100 and 1000), at the paper's start density;
- ``perception``: what a perception model (range-and-bearing with packet loss, bearing and
  target noise and latency) costs the fused training and frozen loops at N = 50, alternating;
  ``perception_draws``: their random numbers alone; ``perception_sensing``: the sensing alone,
  on one trajectory for every model (a uniform H, whose actions ignore the percept); all three
  in :mod:`pssim.bench_perception`;
- ``large`` (full run, or ``--large``): frozen rollouts at N = 10^4, 10^5 and 10^6 with the
  grid index, each in a fresh process: seconds per step, agent-steps/s and peak memory;
- ``memory``: peak resident memory of a fresh process that runs one N = 50 training
  episode, and the tracemalloc peak of the episode itself;
- ``protocol``: the full paper protocol (30 runs x 5000 episodes x 10,000 steps at N = 50)
  on 2 cores, extrapolated from the measured N = 50 training rate.

Timings are the best of a few repetitions (the machine may be shared); compare figures only
within one run. ``quick=True`` uses short episodes and finishes in well under 30 s once the
kernels are compiled (the first use compiles them, a few seconds, cached on disk).
"""

from __future__ import annotations

import json
import math
import os
import platform
import subprocess
import sys
import time
import tracemalloc
from pathlib import Path

import numpy as np

from .config import AgentConfig, ScenarioConfig
from .episode import episode_seeds, evaluate_episode, train_episode, warmup
from .fast.cknn import set_isa
from .kinematic import KinematicWorld
from .model import StreamRandom, run_episode

PAPER_RUNS, PAPER_EPISODES, PAPER_STEPS, PAPER_N = 30, 5000, 10_000, 50


def _best_time(fn, reps: int) -> float:
    best = math.inf
    for _ in range(reps):
        t = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t)
    return best


# -- the reference model ----------------------------------------------------------------------
def reference_rate(N: int, steps: int, agent: AgentConfig | None = None, seed: int = 0) -> float:
    """Agent-steps per second of the reference model (:func:`pssim.model.run_episode`, numpy,
    vectorised over agents, through the point-agent World), learning on."""
    ag = agent or AgentConfig()
    sc = ScenarioConfig(N=N, steps=steps)
    H = np.ones((9, ag.m))
    random = StreamRandom(episode_seeds(seed, 0, 0), N, ag.sigma_rad)
    t0 = time.perf_counter()
    run_episode(KinematicWorld(sc), H, ag, random)
    return N * steps / (time.perf_counter() - t0)


# -- kernel figures --------------------------------------------------------------------------
def kernel_rates(N: int, steps: int, reps: int, agent: AgentConfig | None = None) -> dict:
    """Training and frozen agent-steps/s of the fast path at N (episodes of ``steps``)."""
    ag = agent or AgentConfig()
    sc = ScenarioConfig(N=N, steps=steps)
    train_episode(np.ones((9, ag.m)), ag, sc, 0, steps=min(steps, 50))  # compile
    Hs = []

    def train():
        Ht = np.ones((9, ag.m))
        train_episode(Ht, ag, sc, np.random.SeedSequence([1, 0, len(Hs)]))
        Hs.append(Ht)

    t_train = _best_time(train, reps)
    Hl = Hs[-1]
    t_eval = _best_time(lambda: evaluate_episode(Hl, ag, sc, np.random.SeedSequence(2)), reps)
    return {"N": N, "steps": steps, "train_agent_steps_per_s": N * steps / t_train,
            "frozen_agent_steps_per_s": N * steps / t_eval, "frozen_policy": "learned in one episode"}


def knn_path_rates(N: int, steps: int, reps: int, paths=None) -> dict:
    """The compiled kNN's paths (:func:`pssim.fast.cknn.set_isa`: "avx2" across agents, "avx2-rank"
    per agent, "portable") alternating in this process, each on the same work: the kNN alone,
    replayed warm along one recorded training episode from H = 1 (seed [1, 0, 0]), in ns per
    agent-step, and whole training episodes from H = 1 (seeds [1, 0, 1 + r]), agent-steps/s; best
    of ``reps`` by this thread's CPU time (steadier than the wall clock on a shared machine).
    ``same_H``: every path trained the same H bit for bit."""
    from .fast import cknn
    from .fast.knn import knn_workspace, replay_brute

    best = cknn.set_isa()
    if paths is None:
        paths = ("avx2-rank", "avx2") if best == "avx2" else ("portable",)
    ag, sc = AgentConfig(), ScenarioConfig(N=N, steps=steps)
    k = ag.k
    tp = train_episode(np.ones((9, ag.m)), ag, sc, np.random.SeedSequence([1, 0, 0]), trace=True).trace["positions"]
    xs, ys = np.ascontiguousarray(tp[:, :, 0]), np.ascontiguousarray(tp[:, :, 1])
    knn_s = {p: math.inf for p in paths}
    train_s = {p: math.inf for p in paths}
    hashes: dict[str, set] = {p: set() for p in paths}
    try:
        for r in range(reps):
            for p in paths:
                cknn.set_isa(p)
                nb, ws = np.zeros((N, k), np.int64), knn_workspace(N, k)[0]
                replay_brute(xs[:2], ys[:2], k, nb, ws, np.zeros((1, 1)), False)
                t = time.thread_time()
                replay_brute(xs, ys, k, nb, ws, np.zeros((1, 1)), False)
                knn_s[p] = min(knn_s[p], time.thread_time() - t)
                H = np.ones((9, ag.m))
                t = time.thread_time()
                train_episode(H, ag, sc, np.random.SeedSequence([1, 0, 1 + r]))
                train_s[p] = min(train_s[p], time.thread_time() - t)
                hashes[p].add((r, H.tobytes()))
    finally:
        cknn.set_isa()
    return {"N": N, "steps": steps, "reps": reps,
            "paths": {p: {"knn_ns_per_agent_step": knn_s[p] / (N * xs.shape[0]) * 1e9,
                          "train_agent_steps_per_s": N * steps / train_s[p]} for p in paths},
            "same_H": all(hashes[p] == hashes[paths[0]] for p in paths)}


def env_rates(N: int = 1000, steps: int = 30, reps: int = 3) -> dict:
    """Agent-steps/s of the PettingZoo env (:class:`pssim.envs.SwarmParallelEnv`) with the shipped
    policy acting (states read from the observation dict, actions drawn from H with the rollout's
    action stream, a dict of actions back) and of the World-interface rollout
    (``rollout(..., path="world")``) on the same seeds, alternating; best of ``reps`` by this
    thread's CPU time. ``same_positions``: the env ended where the rollout did, every time."""
    from .envs import SwarmParallelEnv
    from .episode import rollout_seeds
    from .policy import load_policy
    from .rollout import rollout

    pol = load_policy()
    sc = ScenarioConfig(N=N, steps=steps)
    env = SwarmParallelEnv(sc, AgentConfig(k=pol.k, m=pol.m, dtheta_deg=pol.dtheta_deg,
                                           theta_th_deg=pol.theta_th_deg))
    names = env.possible_agents

    def run_env(seed):
        act_rng = np.random.default_rng(rollout_seeds(seed)[1])
        obs, _ = env.reset(seed=seed)
        for _ in range(steps):
            states = np.fromiter(obs.values(), np.int64, N)  # the dict is in agent order (the env's docs)
            acts = pol.actions(states, act_rng.random(N))  # the compiled draw (model.sample_actions' actions)
            obs, *_ = env.step(dict(zip(names, acts.tolist())))
        return env.task.observation.positions

    def run_world(seed):
        return rollout(KinematicWorld(sc), pol, steps, seed, record_positions_every=steps, path="world").positions[-1]

    run_env(100), run_world(100)  # compile / load the kernels
    best = {"env": math.inf, "world": math.inf}
    same = True
    for r in range(reps):
        out = {}
        for name, fn in (("env", run_env), ("world", run_world)):
            t = time.thread_time()
            out[name] = fn(r)
            best[name] = min(best[name], time.thread_time() - t)
        same = same and np.array_equal(out["env"], out["world"])
    env.close()
    return {"N": N, "steps": steps, "reps": reps, "env_agent_steps_per_s": N * steps / best["env"],
            "world_rollout_agent_steps_per_s": N * steps / best["world"], "same_positions": bool(same)}


#: times one training and one frozen episode of a source tree (this one or a baseline) in a
#: fresh process; works with this layout (pssim.episode) and the older one (pssim.kernels)
_TREE_SCRIPT = """
import hashlib, json, sys, time, numpy as np
N, steps, rep = (int(x) for x in sys.argv[1:4])
import os, pssim
if os.path.exists(os.path.join(os.path.dirname(pssim.__file__), "kernels.py")):  # the older layout
    from pssim.kernels import train_episode, evaluate_episode
else:
    from pssim.episode import train_episode, evaluate_episode
from pssim.config import AgentConfig, ScenarioConfig
ag, sc = AgentConfig(), ScenarioConfig(N=N, steps=steps)
train_episode(np.ones((9, ag.m)), ag, sc, np.random.SeedSequence(0), steps=50)
H0 = np.ones((9, ag.m))
train_episode(H0, ag, sc, np.random.SeedSequence([1, 0, 0]))
H = H0.copy()
t = time.perf_counter(); train_episode(H, ag, sc, np.random.SeedSequence([1, 0, 1 + rep])); tt = time.perf_counter() - t
t = time.perf_counter(); evaluate_episode(H0, ag, sc, np.random.SeedSequence(2 + rep)); te = time.perf_counter() - t
sys.stdout.write(json.dumps({"train_s": tt, "frozen_s": te, "H": hashlib.sha256(H.tobytes()).hexdigest()}))
"""


def _time_tree(tree: str, N: int, steps: int, rep: int) -> dict:
    env = {**os.environ, "PYTHONPATH": tree}
    res = subprocess.run([sys.executable, "-c", _TREE_SCRIPT, str(N), str(steps), str(rep)], capture_output=True,
                         text=True, timeout=1800, env=env, cwd=tree)
    if res.returncode != 0:
        last = (res.stderr.strip().splitlines() or ["no output"])[-1]
        raise RuntimeError(f"timing {tree} failed: {last}")
    return json.loads(res.stdout)


def compare_trees(baseline: str, N: int, steps: int, reps: int) -> dict:
    """Training and frozen agent-steps/s of this source tree and of ``baseline`` (another
    checkout's root, e.g. a git worktree of an older commit), timed alternately in fresh
    processes on the same episodes (H first trained one episode from ones); best of ``reps``.
    ``same_H``: both trees trained the same H bit for bit."""
    here = str(Path(__file__).resolve().parents[1])
    best = {"this": [math.inf, math.inf], "baseline": [math.inf, math.inf]}
    same_h = True
    for r in range(reps):
        hashes = []
        for name, tree in (("this", here), ("baseline", baseline)):
            t = _time_tree(tree, N, steps, r)
            best[name][0] = min(best[name][0], t["train_s"])
            best[name][1] = min(best[name][1], t["frozen_s"])
            hashes.append(t["H"])
        same_h = same_h and hashes[0] == hashes[1]
    rate = {name: (N * steps / b[0], N * steps / b[1]) for name, b in best.items()}
    return {"N": N, "steps": steps,
            "train_agent_steps_per_s": rate["this"][0], "baseline_train_agent_steps_per_s": rate["baseline"][0],
            "train_ratio": rate["this"][0] / rate["baseline"][0],
            "frozen_agent_steps_per_s": rate["this"][1], "baseline_frozen_agent_steps_per_s": rate["baseline"][1],
            "frozen_ratio": rate["this"][1] / rate["baseline"][1], "same_H": same_h}


def evaluate_path_rates(N: int, steps: int, reps: int) -> dict:
    """Frozen agent-steps/s at N: the kernel's frozen episode, the evaluate path (rollout() as
    ``pssim evaluate`` calls it, the fused rollout) and the World interface, alternating on
    seeds 0..reps-1 (the same trajectories on all three) with the shipped policy."""
    from .policy import load_policy
    from .rollout import rollout

    pol = load_policy()
    ag = AgentConfig(k=pol.k, m=pol.m, dtheta_deg=pol.dtheta_deg, theta_th_deg=pol.theta_th_deg)
    sc = ScenarioConfig(N=N, steps=steps)
    H = np.ascontiguousarray(pol.H, dtype=np.float64)
    runs = {
        "kernel": lambda seed: evaluate_episode(H, ag, sc, seed),
        "evaluate": lambda seed: rollout(KinematicWorld(sc), pol, steps, seed, record_positions_every=10),
        "world": lambda seed: rollout(KinematicWorld(sc), pol, steps, seed, record_positions_every=10, path="world"),
    }
    for fn in runs.values():  # compile / load the kernels
        fn(10_000)
    times: dict[str, list[float]] = {name: [] for name in runs}
    for seed in range(reps):
        for name, fn in runs.items():
            t = time.perf_counter()
            fn(seed)
            times[name].append(time.perf_counter() - t)
    med = {name: float(np.median(v)) for name, v in times.items()}
    ratio = [k / e for k, e in zip(times["kernel"], times["evaluate"])]
    return {"N": N, "steps": steps, "reps": reps, "policy": "shipped default",
            "kernel_frozen_agent_steps_per_s": N * steps / med["kernel"],
            "evaluate_agent_steps_per_s": N * steps / med["evaluate"],
            "world_agent_steps_per_s": N * steps / med["world"],
            "evaluate_over_kernel": float(np.median(ratio)),
            "world_over_kernel": float(np.median([k / w for k, w in zip(times["kernel"], times["world"])]))}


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
            evaluate_episode(H, ag, sc, np.random.SeedSequence(0), steps=2, knn_method=method)
            t = _best_time(lambda: evaluate_episode(H, ag, sc, np.random.SeedSequence(3), knn_method=method), reps)
            row[f"{method}_agent_steps_per_s"] = N * steps / t
            row[f"{method}_steps_per_s"] = steps / t
        out.append(row)
    return out


_LARGE_SCRIPT = """
import json, math, resource, sys, time
import numpy as np
from pssim.config import AgentConfig, ScenarioConfig
from pssim.episode import evaluate_episode
N, steps = int(sys.argv[1]), int(sys.argv[2])
ag = AgentConfig()
H = np.random.default_rng(0).uniform(0.5, 2.0, (9, ag.m))
sc = ScenarioConfig(N=N, R0=300.0 * math.sqrt(N / 50), steps=steps)
evaluate_episode(H, ag, sc, np.random.SeedSequence(0), steps=1, knn_method="grid")  # compile, first touch
one, full = [], []
for _ in range(2):  # best of two of each (a shared machine)
    t0 = time.perf_counter()
    evaluate_episode(H, ag, sc, np.random.SeedSequence(3), steps=1, knn_method="grid")
    one.append(time.perf_counter() - t0)
    t0 = time.perf_counter()
    evaluate_episode(H, ag, sc, np.random.SeedSequence(3), steps=steps, knn_method="grid")
    full.append(time.perf_counter() - t0)
t0, t1, t2 = 0.0, min(one), min(one) + min(full)
step = (min(full) - min(one)) / (steps - 1)
sys.stdout.write(json.dumps({"N": N, "steps": steps, "one_step_episode_s": t1 - t0, "step_s": step,
                             "agent_steps_per_s": N / step if step > 0 else None,
                             "peak_rss_mib": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0}))
"""


def large_swarm_rates(sizes=(10_000, 100_000, 1_000_000), steps_for=None) -> list[dict]:
    """Frozen-H rollouts of very large swarms with the grid index, each N in a fresh process:
    the marginal seconds per step (an episode of ``steps`` minus one of 1 step, so the start
    state and setup are not counted), agent-steps per second and the process's peak resident
    memory. The start radius keeps the paper's density (R0 = 300 sqrt(N / 50))."""
    steps_for = steps_for or (lambda N: 20 if N <= 100_000 else 6)
    out = []
    for N in sizes:
        try:
            res = subprocess.run([sys.executable, "-c", _LARGE_SCRIPT, str(N), str(steps_for(N))],
                                 capture_output=True, text=True, timeout=900,
                                 env={**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)})
            out.append(json.loads(res.stdout))
        except Exception as exc:  # pragma: no cover - environment dependent
            out.append({"N": N, "error": f"{exc.__class__.__name__}: {exc}"})
    return out


_MEM_SCRIPT = """
import resource, sys, numpy as np
from pssim.episode import train_episode
from pssim.config import AgentConfig, ScenarioConfig
before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
train_episode(np.ones((9, 15)), AgentConfig(), ScenarioConfig(N=50, steps=int(sys.argv[1])), np.random.SeedSequence(0))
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
    train_episode(np.ones((9, 15)), AgentConfig(), ScenarioConfig(N=50, steps=steps), np.random.SeedSequence(0))
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    out["tracemalloc_peak_mib_episode"] = peak / 2 ** 20
    return out


def run_bench(quick: bool = False, baseline: str | None = None, large: bool | None = None) -> dict:
    """Measure everything listed in the module docstring; ``quick`` keeps it under ~30 s.

    ``baseline``: the root of another source tree (a checkout of an older commit) to time
    against this one in the same run (:func:`compare_trees`, result key ``baseline``).
    """
    t_start = time.perf_counter()
    warmup()
    steps = 2000 if quick else PAPER_STEPS
    reps = 1 if quick else 3
    result: dict = {
        "quick": quick,
        "machine": {"python": platform.python_version(), "numpy": np.__version__,
                    "processor": platform.processor() or platform.machine(), "cpu_count": os.cpu_count(),
                    "knn_isa": set_isa()},
        "note": "one core, float64; best of repetitions; compare figures only within one run",
    }
    kern = [kernel_rates(N, steps, reps) for N in (20, 50)]
    result["kernel"] = kern
    result["knn_paths"] = [knn_path_rates(N, steps, reps + 1) for N in (20, 50)]
    if baseline:
        result["baseline"] = {"path": baseline,
                              "rows": [compare_trees(baseline, N, steps, reps + 2) for N in (20, 50)]}
    result["evaluate_path"] = [evaluate_path_rates(N, steps, 3 if quick else 5) for N in (20, 50)]
    try:
        result["env"] = env_rates(1000, 20 if quick else 100, 3)
    except ImportError:  # pettingzoo / gymnasium (the rl extra) not installed
        pass
    ref_steps = 20 if quick else 100
    ref = {N: reference_rate(N, ref_steps) for N in (20, 50)}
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
    from .bench_perception import perception_cost, perception_draw_cost, perception_sensing_cost

    result["perception"] = perception_cost(50, steps, 3 if quick else 5)
    result["perception_draws"] = perception_draw_cost(50, steps, 7, 3 if quick else 5)
    result["perception_sensing"] = perception_sensing_cost(50, steps, 3 if quick else 7)
    if large if large is not None else not quick:
        result["large"] = large_swarm_rates((10_000, 100_000) if quick else (10_000, 100_000, 1_000_000))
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
    """The bench result as a readable table (the CLI prints this; ``--json`` prints the dict), one
    section per measurement (:data:`pssim.bench_format.SECTIONS`)."""
    from .bench_format import SECTIONS

    return "\n".join(line for section in SECTIONS for line in section(res))


def main(argv=None) -> int:
    """``python -m pssim.bench [--quick] [--baseline F] [--json]`` is ``pssim bench``."""
    from .cli import main as cli_main

    return cli_main(["bench", *(sys.argv[1:] if argv is None else argv)])


if __name__ == "__main__":
    sys.exit(main())
