"""One point-agent episode on the fast path: seeds, random numbers, the fused loop, the record.

:func:`train_episode` (learning) and :func:`evaluate_episode` (frozen H) draw the start
state and the random numbers exactly as the reference (:func:`pssim.model.run_episode` with
:class:`pssim.model.StreamRandom`) and the World-interface rollout do: the start state from
the first of three seed sequences, one uniform per agent and step from the second, the
sensory noise (only when sigma > 0) from the third; numpy draws them a chunk of steps at a
time, which gives the same numbers as drawing them step by step. Then
:func:`pssim.fast.episode.episode_loop` runs the chunk.

With ``agent.precision == "float32"`` the loop runs on float32 state (docs/speed.md) except H,
which stays float64 and is updated in place as in the float64 path (the update's sum over agents
is float32, its addition to H float64); positions, headings and the float parameters are rounded
once; the uniforms are drawn as float32 (numpy's 24-bit ``random(dtype=float32)``, other numbers
than the float64 stream's) and the sensory noise drawn as float64 and rounded. The result
record's arrays are float64. The uniforms come from :func:`pssim.fast.rng.uniforms` (numpy's
numbers, drawn in C).
"""

from __future__ import annotations

import math

import numpy as np

from .fast.episode import episode_loop
from .fast.records import Learning, Motion, Swarm, Trace
from .fast.knn import GRID_THRESHOLD, knn_workspace
from .fast.rng import uniforms
from .world import as_seed_sequence
from .model import EpisodeRecord, action_turns_rad, episode_damping, initial_state, polarization, target_at

#: steps of random numbers drawn per numpy call, and per call of the fused loop (each call costs
#: about 26 us of dispatch: 512 steps made that 2-3% of an N = 20 episode; the draws are the same
#: numbers whatever the chunk, tests/test_fast.py)
CHUNK_STEPS = 4096


def episode_seeds(seed: int, run: int = 0, episode: int = 0) -> tuple[np.random.SeedSequence, ...]:
    """(init, actions, noise) seed sequences of training episode ``episode`` of run ``run``."""
    return tuple(np.random.SeedSequence([int(seed), int(run), int(episode)]).spawn(3))


def rollout_seeds(seed: int | np.random.SeedSequence) -> tuple[np.random.SeedSequence, ...]:
    """(init, actions, noise) seed sequences of an evaluation rollout with this seed."""
    if isinstance(seed, np.random.SeedSequence):
        return tuple(seed.spawn(3))
    if isinstance(seed, (int, np.integer)) and not isinstance(seed, bool) and seed >= 0:
        return tuple(np.random.SeedSequence(int(seed)).spawn(3))
    raise ValueError(f"seed must be a non-negative integer or a SeedSequence, got {seed!r}")


def split_seeds(seed) -> tuple:
    """(init, actions, noise) from a SeedSequence or int (spawned into 3) or a tuple of three."""
    if isinstance(seed, (tuple, list)) and len(seed) == 3:
        return tuple(seed)
    if isinstance(seed, (np.random.SeedSequence, int, np.integer)):
        return rollout_seeds(seed)
    raise TypeError("seed must be a SeedSequence (spawned into 3), a tuple of 3 seeds, or an int")


def _is_power_of_two(q: float) -> bool:
    if not (q > 0.0) or not math.isfinite(q):
        return False
    mant, _ = math.frexp(q)
    return mant == 0.5


def _glow_mode(glow: str, eta: float) -> bool:
    q = 1.0 - eta
    if glow == "auto":
        return _is_power_of_two(q)
    if glow == "lazy":
        if not _is_power_of_two(q):
            raise ValueError(f"lazy glow is exact only when 1 - eta is a power of two (eta = {eta})")
        return True
    if glow == "dense":
        return False
    raise ValueError(f"unknown glow mode {glow!r}")


def _use_grid(knn_method: str, n: int) -> bool:
    if knn_method == "auto":
        return n > GRID_THRESHOLD
    if knn_method in ("brute", "grid"):
        return knn_method == "grid"
    raise ValueError(f"unknown kNN method {knn_method!r}")


#: the agent config's precisions and their dtypes
PRECISIONS = {"float64": np.float64, "float32": np.float32}


def precision_dtype(agent) -> type:
    """np.float64 or np.float32: the dtype of the agent config's ``precision`` (float64 without one)."""
    p = getattr(agent, "precision", "float64")
    if p not in PRECISIONS:
        raise ValueError(f"agent.precision must be 'float64' or 'float32', got {p!r}")
    return PRECISIONS[p]


def _checked_inputs(H: np.ndarray, agent, scenario) -> None:
    n, k, m = scenario.N, agent.k, agent.m
    if not 1 <= k < n:
        raise ValueError(f"agent.k = {k} must be in [1, N-1] with N = {n}")
    if H.shape != (9, m):
        raise ValueError(f"H has shape {H.shape}, expected (9, {m})")
    if not (H.dtype == np.float64 and H.flags.c_contiguous):
        raise ValueError("H must be a C-contiguous float64 array (it is updated in place)")


class _LoopState:
    """The fused loop's arrays for one episode, in the loop's precision ``f``: positions and
    headings as components, the glow, the kNN state and workspace, the running sums, the
    training readings' codes (``rules``), state (``rstate``) and the loop's status."""

    def __init__(self, agent, scenario, pos, head, f, learn: bool, perception):
        n, k, m = scenario.N, agent.k, agent.m
        self.px, self.py = np.ascontiguousarray(pos[:, 0], dtype=f), np.ascontiguousarray(pos[:, 1], dtype=f)
        self.hx, self.hy = np.ascontiguousarray(head[:, 0], dtype=f), np.ascontiguousarray(head[:, 1], dtype=f)
        self.rules = training_rules(agent) if learn else np.zeros(4, dtype=np.int64)
        if self.rules[0] == 2 and perception is not None and not getattr(perception, "exact", False):
            raise ValueError("after_arrival = 'remove' needs the exact percept (no perception model)")
        self.rstate = np.array([float(scenario.arrival_radius) ** 2, float(getattr(agent, "baseline_rate", 0.01)),
                                0.0, 0.0])
        self.arrived = np.zeros(n, dtype=np.int64)
        self.status = np.zeros(2, dtype=np.int64)
        rows = 1 if self.rules[3] == 1 else n
        self.G = np.zeros((rows, (9 * m + 7) // 8 * 8), dtype=f) if learn else np.zeros((1, 1), dtype=f)
        self.nbrs = np.zeros((n, k), dtype=np.int64)
        self.have_nbrs = np.zeros(1, dtype=np.int64)
        self.kws = knn_workspace(n, k, f)
        self.scale, self.acc, self.dprev = np.ones(2, dtype=f), np.zeros(1), np.empty(n, dtype=f)
        self.scount, self.acount = np.zeros(9, dtype=np.int64), np.zeros(m, dtype=np.int64)


def _records(agent, scenario, st: _LoopState, cos_a, sin_a, f, learn: bool, lazy: bool) -> tuple:
    """The loop's records (:mod:`pssim.fast.records`): the agents (:class:`Swarm`, ``st``'s
    arrays), the world's and percept's constants (:class:`Motion`: the target and its velocity
    as float64, the step and threshold in the state's type) and the learning's
    (:class:`Learning`: the glow, H and reward constants, then ``st``'s learning arrays)."""
    tx, ty = scenario.target
    vx, vy = scenario.target_velocity
    sw = Swarm(st.px, st.py, st.hx, st.hy, st.nbrs, st.have_nbrs, st.scount, st.acount)
    mo = Motion(cos_a, sin_a, float(tx), float(ty), float(vx), float(vy), float(scenario.dt),
                f(scenario.v * scenario.dt), f(math.cos(agent.theta_th_rad)), f(agent.theta_th_rad))
    ln = Learning(learn, f(1.0 - agent.eta), lazy, float(agent.gamma) if agent.gamma_per == "step" else 0.0,
                  float(agent.h_min), f(scenario.N) if agent.reward_aggregation == "mean" else f(1.0),
                  f(agent.w_d), f(agent.w_o), agent.distance_reward == "sign", agent.cosine_heading == "before",
                  st.G, st.scale, st.acc, st.dprev, st.arrived, st.rules, st.rstate)
    return sw, mo, ln


def run_fast_episode(H: np.ndarray, agent, scenario, seed, *, steps: int | None = None, learn: bool = True,
                     knn_method: str = "auto", trace: bool = False, glow: str = "auto", init_state=None,
                     random_numbers: tuple[np.ndarray, np.ndarray | None] | None = None,
                     perception=None) -> EpisodeRecord:
    """One episode in the fused loop; with ``learn`` ``H`` (9, m) float64 is updated in place.

    Args:
        seed: SeedSequence or int (spawned into init, actions, noise) or the tuple of
            :func:`episode_seeds`.
        init_state: (positions, headings) instead of drawing them from the seed.
        random_numbers: (U (steps, N), NZ (steps, N, 2) radians or None) instead of drawing
            them: the fixed random numbers of the equivalence tests.
        trace: record positions, headings, states and actions after every step.
        perception: a :class:`pssim.config.PerceptionConfig` (docs/model.md 16.1; None: the
            exact percept), with the World path's streams from the episode's init seed.
    """
    _checked_inputs(H, agent, scenario)
    n, k, m = scenario.N, agent.k, agent.m
    steps = scenario.steps if steps is None else int(steps)
    f = precision_dtype(agent)
    init_ss, act_ss, noise_ss = split_seeds(seed)
    if init_state is None:
        pos, head = initial_state(scenario, np.random.default_rng(init_ss))
    else:
        pos, head = (np.array(a, dtype=np.float64) for a in init_state)
    sigma = agent.sigma_rad
    use_noise = sigma > 0 if random_numbers is None else random_numbers[1] is not None
    lazy = learn and _glow_mode(glow, agent.eta)
    turns = action_turns_rad(m, agent.dtheta_deg)
    cos_a, sin_a = np.cos(turns).astype(f), np.sin(turns).astype(f)
    st = _LoopState(agent, scenario, pos, head, f, learn, perception)
    if st.rules[0] == 2:
        knn_method = "brute"  # parked agents far away would stretch the grid
    sw, mo, ln = _records(agent, scenario, st, cos_a, sin_a, f, learn, lazy)
    chunk = max(1, min(CHUNK_STEPS, steps, (1 << 21) // n))
    act_rng, noise_rng = np.random.default_rng(act_ss), np.random.default_rng(noise_ss)
    from .perception import KernelPerception

    sn = KernelPerception(perception, as_seed_sequence(init_ss), n, k).record()
    if trace:
        tp, th, tsa = np.empty((steps, n, 2)), np.empty((steps, n, 2)), np.empty((steps, n, 2), dtype=np.int64)
    no_noise, no_trace = np.zeros((chunk, 1, 2), dtype=f), np.zeros((1, 1, 2))
    no_trace_i = np.zeros((1, 1, 2), dtype=np.int64)
    t = 0
    while t < steps:
        c = min(chunk, steps - t)
        if random_numbers is None:
            nz = noise_rng.normal(0.0, sigma, size=(c, n, 2)).astype(f, copy=False) if use_noise else no_noise
            U = uniforms(act_rng, (c, n), f)  # act_rng.random((c, n), dtype=f), compiled
        else:
            U = np.ascontiguousarray(random_numbers[0][t:t + c], dtype=f)
            nz = np.ascontiguousarray(random_numbers[1][t:t + c], dtype=f) if use_noise else no_noise
        tr = Trace(trace, tp[t:t + c], th[t:t + c], tsa[t:t + c]) if trace else \
            Trace(False, no_trace, no_trace, no_trace_i)
        episode_loop(H, sw, mo, ln, tr, U, nz, use_noise, t, c, _use_grid(knn_method, n), st.kws, st.status, sn)
        t += int(st.status[0])
        if st.status[1]:
            break
    if learn and agent.gamma_per == "episode":
        H[...] = episode_damping(H, agent.gamma, agent.h_min)
    trace_out = {"positions": tp[:t], "headings": th[:t], "states": tsa[:t, :, 0],
                 "actions": tsa[:t, :, 1]} if trace else {}
    return _record(st, scenario, t, learn, trace_out)


def _record(st: _LoopState, scenario, t: int, learn: bool, trace: dict) -> EpisodeRecord:
    """The episode's record from the loop's final state (positions back in float64)."""
    n = scenario.N
    pos = np.column_stack([st.px, st.py]).astype(np.float64, copy=False)
    head = np.column_stack([st.hx, st.hy]).astype(np.float64, copy=False)
    keep = st.arrived == 0 if st.rules[0] == 2 else np.ones(n, dtype=bool)  # removed agents have left
    dist = np.hypot(*(target_at(scenario, t)[None, :] - pos[keep]).T)
    return EpisodeRecord(
        steps=t, mean_reward=float(st.acc[0]) / (n * t) if learn and t else None,
        final_polarization=polarization(head[keep]), final_mean_distance=float(dist.mean()),
        state_counts=st.scount, action_counts=st.acount, positions=pos, headings=head, trace=trace,
    )


def training_rules(agent) -> np.ndarray:
    """The training readings of docs/model.md section 6.1 as the kernel's int64[4] codes."""
    from .config import AFTER_ARRIVAL, EPISODE_END, GLOW, REWARD_BASELINE

    return np.array([AFTER_ARRIVAL.index(getattr(agent, "after_arrival", "learn")),
                     EPISODE_END.index(getattr(agent, "episode_end", "steps")),
                     REWARD_BASELINE.index(getattr(agent, "reward_baseline", "none")),
                     GLOW.index(getattr(agent, "glow", "agent"))], dtype=np.int64)


def train_episode(H: np.ndarray, agent, scenario, seed, **kw) -> EpisodeRecord:
    """One learning episode on the fast path; ``H`` is updated in place (see :func:`run_fast_episode`)."""
    return run_fast_episode(H, agent, scenario, seed, learn=True, **kw)


def evaluate_episode(H: np.ndarray, agent, scenario, seed, **kw) -> EpisodeRecord:
    """One frozen-H episode on the fast path (H is not changed): the same trajectory as
    :func:`pssim.rollout.rollout` in the point-agent world with the same seed."""
    return run_fast_episode(np.array(H, dtype=np.float64, order="C"), agent, scenario, seed, learn=False, **kw)


def warmup() -> None:
    """Compile (or load from the on-disk cache) every kernel with a tiny run."""
    from .config import AgentConfig, ScenarioConfig

    sc = ScenarioConfig(N=8, steps=3)
    H = np.ones((9, 5))
    train_episode(H, AgentConfig(k=3, m=5), sc, 0)
    train_episode(H, AgentConfig(k=3, m=5, eta=0.3, sigma_deg=2.0, reward_aggregation="mean"), sc, 0)
    train_episode(H, AgentConfig(k=3, m=5, distance_reward="sign", cosine_heading="before", gamma_per="episode"),
                  sc, 0)
    evaluate_episode(H, AgentConfig(k=3, m=5), sc, 0, knn_method="grid")
