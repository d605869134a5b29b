"""What the perception models cost the fast path (the ``perception*`` sections of ``pssim bench``).

- :func:`perception_cost`: training episodes in the fused loop with the exact percept and with
  each of :data:`BENCH_PERCEPTIONS`, alternating, and the frozen loop with all of them;
- :func:`perception_sensing_cost`: the sensing alone, on one trajectory for every model;
- :func:`perception_draw_cost`: their random numbers alone.

:func:`pssim.bench.run_bench` calls all three; docs/speed.md and docs/model.md section 16 cite them.
"""

from __future__ import annotations

import time

import numpy as np

from .bench import PAPER_STEPS
from .config import AgentConfig, ScenarioConfig
from .episode import episode_seeds, evaluate_episode, train_episode


#: the perception models the bench prices, one level each (the stress suite's kind; docs/model.md 16.1)
BENCH_PERCEPTIONS = {
    "range 150": {"model": "range_bearing", "range_m": 150.0},
    "latency 2": {"latency_steps": 2},
    "range + latency": {"model": "range_bearing", "range_m": 150.0, "latency_steps": 2},
    "packet loss 0.2": {"model": "range_bearing", "range_m": 150.0, "packet_loss": 0.2},
    "bearing noise 10 deg": {"model": "range_bearing", "range_m": 150.0, "bearing_noise_deg": 10.0},
    "target noise 5 deg": {"target_bearing_noise_deg": 5.0},
    "all of them": {"model": "range_bearing", "range_m": 150.0, "packet_loss": 0.2, "bearing_noise_deg": 10.0,
                    "latency_steps": 2, "target_bearing_noise_deg": 5.0},
}


def _perception_cases() -> dict:
    """The exact percept (None) and each of :data:`BENCH_PERCEPTIONS` as a config."""
    from .config import PerceptionConfig

    return {"exact": None, **{k: PerceptionConfig(**v) for k, v in BENCH_PERCEPTIONS.items()}}


def perception_cost(N: int = 50, steps: int = PAPER_STEPS, reps: int = 5) -> dict:
    """Training episodes in the fused loop with the exact percept and with each of
    :data:`BENCH_PERCEPTIONS`, alternating on the same seeds in the same process (medians), and
    the frozen loop with all of them: what a perception model costs the kernel (issue 10: at
    most 20% at N = 50)."""
    ag = AgentConfig()
    sc = ScenarioConfig(N=N, steps=steps)
    cases = _perception_cases()
    for c in cases.values():  # compile / load
        train_episode(np.ones((9, ag.m)), ag, sc, episode_seeds(0, 0, 0), steps=3, perception=c)
    Ht = np.ones((9, ag.m))
    train_episode(Ht, ag, sc, episode_seeds(0, 0, 0))  # a learned H for the frozen runs
    times: dict[str, list[float]] = {k: [] for k in cases}
    frozen: dict[str, list[float]] = {"exact": [], "all of them": []}
    for r in range(reps):
        seed = episode_seeds(1, 0, r)
        for key, c in cases.items():
            t0 = time.perf_counter()
            train_episode(np.ones((9, ag.m)), ag, sc, seed, perception=c)
            times[key].append(time.perf_counter() - t0)
        for key in frozen:
            t0 = time.perf_counter()
            evaluate_episode(Ht, ag, sc, seed, perception=cases[key])
            frozen[key].append(time.perf_counter() - t0)
    med = {k: float(np.median(v)) for k, v in times.items()}
    fmed = {k: float(np.median(v)) for k, v in frozen.items()}
    return {"N": N, "steps": steps, "reps": reps, "models": BENCH_PERCEPTIONS, "train_seconds": med,
            "train_cost": {k: med[k] / med["exact"] - 1.0 for k in cases if k != "exact"},
            "train_cost_paired": {k: float(np.median(np.array(times[k]) / np.array(times["exact"]))) - 1.0
                                  for k in cases if k != "exact"},
            "frozen_seconds": fmed, "frozen_cost_all": fmed["all of them"] / fmed["exact"] - 1.0}


def perception_sensing_cost(N: int = 50, steps: int = PAPER_STEPS, reps: int = 5) -> dict:
    """What each of :data:`BENCH_PERCEPTIONS` costs to sense, apart from how it changes the
    swarm's motion: frozen episodes with a uniform H, whose actions do not depend on the
    percept, so every model moves the agents along the same trajectory (``same_trajectory``
    checks it) and the kNN does the same work. The extra time over the exact percept, paired per
    seed, in ns per agent-step and as a share of a learning episode of the exact percept
    (medians over reps, alternating in one process)."""
    ag = AgentConfig()
    sc = ScenarioConfig(N=N, steps=steps)
    cases = _perception_cases()
    H1 = np.ones((9, ag.m))
    for c in cases.values():  # compile / load
        evaluate_episode(H1, ag, sc, episode_seeds(0, 0, 0), steps=3, perception=c)
    train_episode(np.ones((9, ag.m)), ag, sc, episode_seeds(0, 0, 0), steps=3)
    times: dict[str, list[float]] = {k: [] for k in cases}
    train: list[float] = []
    finals: dict[str, np.ndarray] = {}
    for r in range(reps):
        seed = episode_seeds(1, 0, r)
        t0 = time.perf_counter()
        train_episode(np.ones((9, ag.m)), ag, sc, seed)
        train.append(time.perf_counter() - t0)
        for key, c in cases.items():
            t0 = time.perf_counter()
            rec = evaluate_episode(H1, ag, sc, seed, perception=c)
            times[key].append(time.perf_counter() - t0)
            if r == 0:
                finals[key] = rec.positions
    ex, tr, aps = np.array(times["exact"]), float(np.median(train)), N * steps
    extra = {k: np.array(v) - ex for k, v in times.items() if k != "exact"}
    return {"N": N, "steps": steps, "reps": reps,
            "same_trajectory": all(np.array_equal(finals["exact"], v) for v in finals.values()),
            "train_ns_per_agent_step": tr / aps * 1e9, "frozen_ns_per_agent_step": float(np.median(ex)) / aps * 1e9,
            "ns_per_agent_step": {k: float(np.median(d)) / aps * 1e9 for k, d in extra.items()},
            "share_of_training": {k: float(np.median(d)) / tr for k, d in extra.items()}}


def perception_draw_cost(N: int = 50, steps: int = PAPER_STEPS, k: int = 7, reps: int = 5) -> dict:
    """What the perception models' random numbers alone cost, as a share of a training episode at
    N agents (alternating in one process, medians): ``steps`` steps of
    :func:`pssim.fast.sense.draw_step` with packet loss and bearing noise (one SFC64 word and a
    table lookup per slot) and with target noise (one word per agent)."""
    from numba import njit

    from .config import PerceptionConfig
    from .fast.sense import draw_step
    from .perception import PerceptionDraws

    ag = AgentConfig()
    sc = ScenarioConfig(N=N, steps=steps)
    train_episode(np.ones((9, ag.m)), ag, sc, episode_seeds(0, 0, 0), steps=3)
    cfgs = {"slots: loss and bearing (N k words per step)": PerceptionConfig(packet_loss=0.2, bearing_noise_deg=10.0,
                                                                             model="range_bearing", range_m=150.0),
            "target (N words per step)": PerceptionConfig(target_bearing_noise_deg=5.0)}

    @njit
    def loop(steps, n, k, use_loss, thr, use_berr, btab, use_terr, ttab, st, lost, bc, bs, tc, ts):
        for _ in range(steps):
            draw_step(st, n, k, use_loss, thr, use_berr, btab, use_terr, ttab, lost, bc, bs, tc, ts)

    def run(c):
        a = PerceptionDraws(c, np.random.SeedSequence(0), N, k).kernel_args()
        return lambda: loop(steps, N, k, *a)

    fns = {key: run(c) for key, c in cfgs.items()}
    for fn in fns.values():
        fn()  # compile
    times: dict[str, list[float]] = {"episode": [], **{key: [] for key in fns}}
    for r in range(reps):
        t0 = time.perf_counter()
        train_episode(np.ones((9, ag.m)), ag, sc, episode_seeds(1, 0, r))
        times["episode"].append(time.perf_counter() - t0)
        for key, fn in fns.items():
            t0 = time.perf_counter()
            fn()
            times[key].append(time.perf_counter() - t0)
    med = {key: float(np.median(v)) for key, v in times.items()}
    return {"N": N, "steps": steps, "k": k, "reps": reps, "seconds": med,
            "share_of_episode": {key: med[key] / med["episode"] for key in fns}}


__all__ = ["BENCH_PERCEPTIONS", "perception_cost", "perception_sensing_cost", "perception_draw_cost"]
