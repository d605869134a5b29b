"""The float32 fast path (agent.precision = "float32", docs/speed.md "float32").

float32 cannot equal the float64 model bit for bit, so its check is statistical: R independent
training runs per precision (N = 10, k = 3, paper agent otherwise, 5 episodes of 200 steps, H
from 1), three figures per run from its last episode:

- the mean reward per agent-step;
- the fraction of agent-steps in state 4 (neighbours and target both aligned);
- the fraction of straight actions (a = 7 of 15).

Each figure: Welch's z of the float32 runs against the float64 runs, two-sided; the test rejects
when any |z| exceeds 2.935 (level 0.01 over the three figures, Bonferroni, normal approximation
at R = 60). The CI-sized test (R = 60 per group, fixed seeds, about 2 s warm) asserts that the
float32 path is not rejected and that a planted bug is: the float32 path with a wrong percept
constant, cos(11 deg) for cos(10 deg); its z there: mean reward -0.50, state 4 -2.11, straight
-0.52 for float32, and the bug is caught by the state-4 fraction. The slow test repeats both
with 20 independent seed sets (measured 2026-12-22): float32 rejected 0/20 (the level is
0.01), the planted bug rejected 17/20, a power of 0.85 (95% interval 0.62-0.97) against a
1-degree error in the percept threshold; a smaller error is not reliably seen at this R.
Measured again after H became float64 inside the float32 path (2026-12-22, twelfth session):
0/20 and 17/20. These runs are too short (H far below 10^5) to see what float32 H did late in a
paper run; docs/results/protocol_float32_h64 compares the whole protocol instead, and
tests/test_h_update.py checks that float32 glow adds to a float64 H at 3 x 10^5.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import pssim.episode as E
from pssim.config import AgentConfig, ConfigError, ScenarioConfig
from pssim.episode import episode_seeds, train_episode
from pssim.fast.knn import knn
from pssim.model import knn_indices

R = 60
Z_CRIT = 2.935  # two-sided, 0.01 / 3 figures
FIGURES = ("mean reward", "state 4 fraction", "straight fraction")


def _runs(precision: str, seed0: int, r: int = R) -> np.ndarray:
    agent, scen = AgentConfig(k=3, precision=precision), ScenarioConfig(N=10, steps=200)
    out = []
    for run in range(r):
        H = np.ones((9, agent.m))
        for ep in range(5):
            rec = train_episode(H, agent, scen, episode_seeds(seed0, run, ep))
        s, a = rec.state_counts, rec.action_counts
        out.append((rec.mean_reward, s[4] / s.sum(), a[agent.m // 2] / a.sum()))
    return np.array(out)


def _z(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return (a.mean(0) - b.mean(0)) / np.sqrt(a.var(0, ddof=1) / len(a) + b.var(0, ddof=1) / len(b))


def _rejected(a: np.ndarray, b: np.ndarray) -> bool:
    return bool(np.any(np.abs(_z(a, b)) > Z_CRIT))


class _PlantedBug:
    """The float32 path with a wrong constant: the percept's cos(theta_th) of 11 deg, not 10."""

    def __init__(self, monkeypatch):
        loop = E.episode_loop

        def wrong(*args):
            args = list(args)
            if args[1].px.dtype == np.float32:  # the Motion record's cos_th, theta_th
                args[2] = args[2]._replace(cos_th=np.float32(math.cos(math.radians(11.0))),
                                           theta_th=np.float32(math.radians(11.0)))
            return loop(*args)

        monkeypatch.setattr(E, "episode_loop", wrong)


def test_float32_agrees_with_float64_and_rejects_a_planted_bug(monkeypatch):
    f64, f32 = _runs("float64", 101), _runs("float32", 202)
    assert not _rejected(f32, f64), dict(zip(FIGURES, _z(f32, f64).round(2)))
    _PlantedBug(monkeypatch)
    bug = _runs("float32", 202)
    assert _rejected(bug, f64), dict(zip(FIGURES, _z(bug, f64).round(2)))


@pytest.mark.slow
def test_float32_agreement_size_and_power(monkeypatch):
    """20 independent seed sets: float32 rejected at most 2 times (level 0.01: expected 0.2),
    the planted bug at least 15 times (measured 0/20 and 17/20: power 0.85)."""
    reps = 20
    f64 = [_runs("float64", 1000 + i) for i in range(reps)]
    null = [_rejected(_runs("float32", 2000 + i), f64[i]) for i in range(reps)]
    _PlantedBug(monkeypatch)
    power = [_rejected(_runs("float32", 2000 + i), f64[i]) for i in range(reps)]
    print(f"float32 rejected {sum(null)}/{reps}, planted bug rejected {sum(power)}/{reps}")
    assert sum(null) <= 2 and sum(power) >= 15


def test_float32_state_is_float32_and_h_stays_float64():
    """The positions and headings are float32 numbers; H is not rounded (it stays float64 in the
    float32 path: float32 H swallowed the increments late in a paper run)."""
    agent, scen = AgentConfig(k=3, precision="float32"), ScenarioConfig(N=10, steps=50)
    H = np.ones((9, agent.m))
    rec = train_episode(H, agent, scen, 0)
    assert H.dtype == np.float64 and not np.array_equal(H, np.ones_like(H))
    for x in (rec.positions, rec.headings):  # float32 numbers, handed back as float64
        assert x.dtype == np.float64 and np.array_equal(x, x.astype(np.float32))
    assert not np.array_equal(H, H.astype(np.float32))


def test_float32_knn_sets_are_the_models_of_the_rounded_positions():
    rng = np.random.default_rng(3)
    for trial in range(40):
        n = int(rng.integers(9, 70))
        k = int(rng.integers(1, min(12, n - 1) + 1))
        p = (rng.normal(size=(n, 2)) * 40).astype(np.float32)
        if trial % 3 == 0:
            p = np.round(p)  # ties at the k-th distance
        ref = knn_indices(p.astype(np.float64), k)
        assert np.array_equal(knn(p, k, "brute"), ref) and np.array_equal(knn(p, k, "grid"), ref)


@pytest.mark.parametrize("precision", ["float64", "float32"])
def test_shared_lazy_glow_equals_dense_past_its_renormalisation(precision):
    """The shared glow's lazy scale is renormalised like the per-agent one: before, it overflowed
    after ~1024 steps at eta = 0.5 (128 in float32) and H fell to h_min."""
    agent, scen = AgentConfig(k=3, glow="shared", precision=precision), ScenarioConfig(N=10, steps=1100)
    Hs = []
    for glow in ("lazy", "dense"):
        H = np.ones((9, agent.m))
        train_episode(H, agent, scen, 0, glow=glow)
        Hs.append(H)
    assert np.array_equal(Hs[0], Hs[1]) and Hs[0].max() > 10 * agent.h_min


def test_precision_is_checked_in_one_line():
    with pytest.raises(ConfigError, match="agent.precision must be 'float64' or 'float32', got 'float16'"):
        AgentConfig(precision="float16")
    assert AgentConfig().precision == "float64"
