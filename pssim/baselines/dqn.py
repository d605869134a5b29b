"""The DQN baseline (paper Section 3.3.2), in numpy only.

Network: 9 one-hot percept states -> 64 ReLU -> 64 ReLU -> m Q-values (m = 15 in the paper),
5,775 parameters for m = 15 (the PS agent has 9 * 15 = 135 edge weights). One network is
shared by all agents and learns from every agent's transitions, as the PS H-matrix does.

Training (:func:`train_dqn`) runs in the point-agent world through the World interface with
the PS percept (:func:`pssim.model.percept_states`), the PS reward
(:func:`pssim.model.rewards`) and the PS action set (turn (a - (m-1)/2) * dtheta):

- transition of agent i at step t: (s_i(t), a_i(t), R_i(t), s_i(t+1)); episodes are truncated
  (no terminal states), so targets always bootstrap: y = R + gamma_q * max_a' Q_target(s', a');
- experience replay: a ring buffer of ``buffer_size`` transitions, uniform minibatches;
- target network: a copy of the online network, refreshed every ``target_sync`` updates;
- epsilon-greedy exploration, epsilon decaying linearly from ``eps_start`` to ``eps_end``
  over the first ``eps_decay_fraction`` of all steps;
- loss 0.5 * (Q(s,a) - y)^2 averaged over the batch (or Huber), Adam (or plain SGD).

Defaults are deliberately small (a baseline, trained in seconds to minutes):
``episodes=20``, ``steps=1000`` with the scenario's N. The paper's scale
(5000 episodes x 10,000 steps, N = 50) is reachable through :class:`DQNConfig`, at roughly
0.2-0.5 ms per environment step with one update per step.

Everything is seeded from one integer through ``numpy.random.SeedSequence``: the same seed
and config give bit-identical weights on the same machine.

A trained network is frozen into :class:`DQNController` (greedy or softmax over Q) for
:func:`pssim.rollout.rollout`. Weights are saved as JSON (``format: "pssim-dqn"``).
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import asdict, dataclass, fields
from pathlib import Path
from typing import Any, Callable

import numpy as np

from ..config import AgentConfig, ScenarioConfig
from ..errors import PssimError
from ..episode import episode_seeds
from ..model import percept_states, polarization, agent_rewards
from ..fileio import atomic_write_text
from ..model import action_turns_deg
from ..policy import Policy

FORMAT = "pssim-dqn"
N_STATES = 9


class DQNError(PssimError, ValueError):
    """A DQN option or weights file is invalid (one-line message)."""


# -- network ------------------------------------------------------------------------------
class MLP:
    """A fully connected ReLU network with a linear output layer.

    ``layers`` is a list of (W, b) with W of shape (in, out). Initialisation: He-uniform
    weights, zero biases, drawn from the given Generator.
    """

    def __init__(self, sizes: tuple[int, ...] = (9, 64, 64, 15), rng: np.random.Generator | None = None,
                 layers: list[tuple[np.ndarray, np.ndarray]] | None = None):
        self.sizes = tuple(int(s) for s in sizes)
        if layers is None:
            rng = rng if rng is not None else np.random.default_rng(0)
            layers = []
            for fan_in, fan_out in zip(self.sizes[:-1], self.sizes[1:]):
                lim = math.sqrt(6.0 / fan_in)
                layers.append((rng.uniform(-lim, lim, size=(fan_in, fan_out)), np.zeros(fan_out)))
        self.layers = [(np.array(W, dtype=np.float64), np.array(b, dtype=np.float64)) for W, b in layers]

    @property
    def n_params(self) -> int:
        return int(sum(W.size + b.size for W, b in self.layers))

    def params(self) -> list[np.ndarray]:
        return [p for W, b in self.layers for p in (W, b)]

    def copy(self) -> "MLP":
        return MLP(self.sizes, layers=[(W.copy(), b.copy()) for W, b in self.layers])

    def load_from(self, other: "MLP") -> None:
        for (W, b), (W2, b2) in zip(self.layers, other.layers):
            W[...] = W2
            b[...] = b2

    def forward(self, x: np.ndarray, keep: bool = False):
        """Q-values (B, out) for inputs (B, in); with ``keep`` also the activations for backward."""
        acts = [x]
        h = x
        last = len(self.layers) - 1
        for i, (W, b) in enumerate(self.layers):
            z = h @ W + b
            h = z if i == last else np.maximum(z, 0.0)
            acts.append(h)
        return (h, acts) if keep else h

    def backward(self, acts: list[np.ndarray], dout: np.ndarray) -> list[np.ndarray]:
        """Gradients [dW0, db0, dW1, db1, ...] of sum(dout * output) w.r.t. the parameters."""
        grads: list[np.ndarray] = []
        d = dout
        for i in range(len(self.layers) - 1, -1, -1):
            W, _ = self.layers[i]
            h_in = acts[i]
            grads.append(d.sum(axis=0))  # db
            grads.append(h_in.T @ d)  # dW
            if i > 0:
                d = (d @ W.T) * (acts[i] > 0)
        grads.reverse()  # now [dW0, db0, ...]
        return grads

    def to_dict(self) -> dict[str, Any]:
        return {"sizes": list(self.sizes), "layers": [{"W": W.tolist(), "b": b.tolist()} for W, b in self.layers]}

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> "MLP":
        sizes = tuple(int(s) for s in data["sizes"])
        layers = [(np.array(L["W"], dtype=np.float64), np.array(L["b"], dtype=np.float64)) for L in data["layers"]]
        if len(layers) != len(sizes) - 1 or any(W.shape != (a, b) or bb.shape != (b,)
                                                for (W, bb), a, b in zip(layers, sizes[:-1], sizes[1:])):
            raise DQNError("dqn weights: layer shapes do not match 'sizes'")
        return cls(sizes, layers=layers)


def one_hot(states: np.ndarray, n: int = N_STATES) -> np.ndarray:
    x = np.zeros((len(states), n))
    x[np.arange(len(states)), states] = 1.0
    return x


class Adam:
    def __init__(self, params: list[np.ndarray], lr: float = 1e-3, b1: float = 0.9, b2: float = 0.999,
                 eps: float = 1e-8):
        self.params, self.lr, self.b1, self.b2, self.eps = params, lr, b1, b2, eps
        self.m = [np.zeros_like(p) for p in params]
        self.v = [np.zeros_like(p) for p in params]
        self.t = 0

    def step(self, grads: list[np.ndarray]) -> None:
        self.t += 1
        c1 = 1.0 - self.b1 ** self.t
        c2 = 1.0 - self.b2 ** self.t
        for p, g, m, v in zip(self.params, grads, self.m, self.v):
            m *= self.b1
            m += (1.0 - self.b1) * g
            v *= self.b2
            v += (1.0 - self.b2) * g * g
            p -= self.lr * (m / c1) / (np.sqrt(v / c2) + self.eps)


class SGD:
    def __init__(self, params: list[np.ndarray], lr: float = 1e-2):
        self.params, self.lr = params, lr

    def step(self, grads: list[np.ndarray]) -> None:
        for p, g in zip(self.params, grads):
            p -= self.lr * g


# -- replay -------------------------------------------------------------------------------
class ReplayBuffer:
    """Ring buffer of (s, a, r, s') with integer states and actions."""

    def __init__(self, capacity: int):
        self.capacity = int(capacity)
        self.s = np.zeros(self.capacity, dtype=np.int64)
        self.a = np.zeros(self.capacity, dtype=np.int64)
        self.r = np.zeros(self.capacity)
        self.s2 = np.zeros(self.capacity, dtype=np.int64)
        self.size = 0
        self.pos = 0

    def add(self, s: np.ndarray, a: np.ndarray, r: np.ndarray, s2: np.ndarray) -> None:
        n = len(s)
        idx = (self.pos + np.arange(n)) % self.capacity
        self.s[idx], self.a[idx], self.r[idx], self.s2[idx] = s, a, r, s2
        self.pos = int((self.pos + n) % self.capacity)
        self.size = min(self.capacity, self.size + n)

    def sample(self, rng: np.random.Generator, batch: int):
        idx = rng.integers(0, self.size, size=batch)
        return self.s[idx], self.a[idx], self.r[idx], self.s2[idx]


# -- config and learner -------------------------------------------------------------------
@dataclass(frozen=True)
class DQNConfig:
    """DQN hyper-parameters (the paper gives only the architecture; the rest are standard).

    Attributes:
        hidden: hidden layer widths (paper: two layers of 64).
        episodes, steps: training episodes and steps per episode (small by default).
        discount: the DQN discount factor gamma_q.
        lr: learning rate; optimizer: "adam" or "sgd"; loss: "mse" or "huber".
        batch_size, buffer_size, warmup: minibatch, replay capacity, transitions before learning.
        train_every: environment steps between gradient updates; updates_per_step: updates then.
        target_sync: gradient updates between target-network refreshes.
        eps_start, eps_end, eps_decay_fraction: linear epsilon schedule over all steps.
        grad_clip: clip the global gradient norm (0 = off).
        seed: root seed; run: the independent run of that seed (run r starts its episodes where
            PS training run r does; run 0 is the single DQN of earlier versions, bit for bit).
    """

    hidden: tuple[int, ...] = (64, 64)
    episodes: int = 20
    steps: int = 1000
    discount: float = 0.9
    lr: float = 1e-3
    optimizer: str = "adam"
    loss: str = "mse"
    batch_size: int = 64
    buffer_size: int = 50_000
    warmup: int = 1000
    train_every: int = 1
    updates_per_step: int = 1
    target_sync: int = 500
    eps_start: float = 1.0
    eps_end: float = 0.05
    eps_decay_fraction: float = 0.5
    grad_clip: float = 10.0
    seed: int = 0
    run: int = 0

    def __post_init__(self) -> None:
        def check(ok, msg):
            if not ok:
                raise DQNError(f"dqn: {msg}")
        object.__setattr__(self, "hidden", tuple(int(h) for h in self.hidden))
        check(len(self.hidden) >= 1 and all(h >= 1 for h in self.hidden), f"hidden must be positive widths, got {self.hidden}")
        for name in ("episodes", "steps", "batch_size", "buffer_size", "train_every", "target_sync"):
            v = getattr(self, name)
            check(isinstance(v, int) and v >= 1, f"{name} must be an integer >= 1, got {v!r}")
        check(isinstance(self.run, int) and self.run >= 0, f"run must be an integer >= 0, got {self.run!r}")
        check(isinstance(self.warmup, int) and self.warmup >= 0, f"warmup must be >= 0, got {self.warmup!r}")
        check(isinstance(self.updates_per_step, int) and self.updates_per_step >= 0,
              f"updates_per_step must be >= 0, got {self.updates_per_step!r}")
        check(0.0 <= self.discount < 1.0, f"discount must be in [0, 1), got {self.discount!r}")
        check(self.lr > 0, f"lr must be > 0, got {self.lr!r}")
        check(self.optimizer in ("adam", "sgd"), f"optimizer must be 'adam' or 'sgd', got {self.optimizer!r}")
        check(self.loss in ("mse", "huber"), f"loss must be 'mse' or 'huber', got {self.loss!r}")
        check(0.0 <= self.eps_end <= self.eps_start <= 1.0, "need 0 <= eps_end <= eps_start <= 1")
        check(0.0 < self.eps_decay_fraction <= 1.0, "eps_decay_fraction must be in (0, 1]")
        check(self.grad_clip >= 0, "grad_clip must be >= 0")
        check(isinstance(self.seed, int) and self.seed >= 0, f"seed must be an integer >= 0, got {self.seed!r}")

    def replace(self, **kw) -> "DQNConfig":
        d = asdict(self)
        unknown = set(kw) - {f.name for f in fields(self)}
        if unknown:
            raise DQNError(f"dqn: unknown option(s) {sorted(unknown)}")
        d.update(kw)
        return DQNConfig(**d)


class DQNLearner:
    """Online and target networks, optimizer and the TD update on a minibatch."""

    def __init__(self, m: int, cfg: DQNConfig, rng: np.random.Generator):
        self.cfg = cfg
        self.net = MLP((N_STATES, *cfg.hidden, m), rng)
        self.target = self.net.copy()
        opt = Adam if cfg.optimizer == "adam" else SGD
        self.opt = opt(self.net.params(), lr=cfg.lr)
        self.updates = 0

    def loss_and_grads(self, s, a, r, s2, net: MLP | None = None):
        """TD loss on a batch and its gradients w.r.t. the online network (targets held fixed)."""
        net = net or self.net
        q2 = self.target.forward(one_hot(s2))
        y = r + self.cfg.discount * q2.max(axis=1)
        q, acts = net.forward(one_hot(s), keep=True)
        b = len(s)
        err = q[np.arange(b), a] - y
        if self.cfg.loss == "huber":
            loss = float(np.mean(np.where(np.abs(err) <= 1.0, 0.5 * err * err, np.abs(err) - 0.5)))
            derr = np.clip(err, -1.0, 1.0)
        else:
            loss = float(np.mean(0.5 * err * err))
            derr = err
        dq = np.zeros_like(q)
        dq[np.arange(b), a] = derr / b
        return loss, net.backward(acts, dq)

    def update(self, s, a, r, s2) -> float:
        loss, grads = self.loss_and_grads(s, a, r, s2)
        if self.cfg.grad_clip > 0:
            norm = math.sqrt(sum(float(np.sum(g * g)) for g in grads))
            if norm > self.cfg.grad_clip:
                grads = [g * (self.cfg.grad_clip / norm) for g in grads]
        self.opt.step(grads)
        self.updates += 1
        if self.updates % self.cfg.target_sync == 0:
            self.target.load_from(self.net)
        return loss


# -- frozen controller --------------------------------------------------------------------
class DQNController:
    """A frozen Q-network as a rollout controller (greedy, or softmax with a temperature)."""

    def __init__(self, net: MLP, k: int = 7, dtheta_deg: float = 5.0, theta_th_deg: float = 10.0, mode: str = "greedy",
                 temperature: float = 0.1, provenance: dict | None = None):
        if mode not in ("greedy", "softmax"):
            raise DQNError(f"dqn: mode must be 'greedy' or 'softmax', got {mode!r}")
        if mode == "softmax" and not temperature > 0:
            raise DQNError(f"dqn: temperature must be > 0, got {temperature!r}")
        self.net = net
        self.m = net.sizes[-1]
        self.k, self.dtheta_deg, self.theta_th_deg = int(k), float(dtheta_deg), float(theta_th_deg)
        self.theta_th_rad = math.radians(theta_th_deg)
        self.turns = np.radians(action_turns_deg(self.m, self.dtheta_deg))
        self.mode, self.temperature = mode, float(temperature)
        self.provenance = provenance or {}
        self.Q = net.forward(np.eye(N_STATES))  # the network only ever sees 9 inputs
        self._cum = np.cumsum(self._probs(), axis=1)

    def _probs(self) -> np.ndarray:
        if self.mode == "greedy":
            P = np.zeros_like(self.Q)
            P[np.arange(N_STATES), np.argmax(self.Q, axis=1)] = 1.0
            return P
        z = (self.Q - self.Q.max(axis=1, keepdims=True)) / self.temperature
        e = np.exp(z)
        return e / e.sum(axis=1, keepdims=True)

    def q_table(self) -> np.ndarray:
        return self.Q.copy()

    def probabilities(self) -> np.ndarray:
        """(9, m) action probabilities of the frozen controller."""
        return self._probs()

    def as_policy(self, floor: float = 1e-9) -> Policy:
        """The controller's action table as a PS :class:`Policy` (for inspection and comparison)."""
        P = self._probs()
        return Policy(np.maximum(P, floor), k=self.k, dtheta_deg=self.dtheta_deg, theta_th_deg=self.theta_th_deg,
                      provenance={"source": "dqn", "mode": self.mode})

    def decide(self, obs, act_rng: np.random.Generator, noise: np.ndarray | None):
        states = percept_states(obs.positions, obs.headings, obs.target, self.k, self.theta_th_rad, noise)
        if self.mode == "greedy":
            actions = np.argmax(self.Q[states], axis=1)
        else:
            u = act_rng.random(obs.n)
            cum = self._cum[states]
            actions = np.minimum(np.sum(cum <= (u * cum[:, -1])[:, None], axis=1), self.m - 1)
        return self.turns[actions], states, actions.astype(np.int64)

    # files
    def to_dict(self) -> dict[str, Any]:
        return {"format": FORMAT, "version": 1, "k": self.k, "m": self.m, "dtheta_deg": self.dtheta_deg,
                "theta_th_deg": self.theta_th_deg, "n_params": self.net.n_params, "network": self.net.to_dict(),
                "provenance": self.provenance}

    def save(self, path: str | Path) -> Path:
        atomic_write_text(path, json.dumps(self.to_dict()) + "\n")
        return Path(path)

    @classmethod
    def load(cls, path: str | Path, mode: str = "greedy", temperature: float = 0.1) -> "DQNController":
        try:
            data = json.loads(Path(path).read_text(encoding="utf-8"))
        except OSError as exc:
            raise DQNError(f"{path}: cannot read ({exc.strerror})") from None
        except ValueError as exc:
            raise DQNError(f"{path}: not JSON ({exc})") from None
        if not isinstance(data, dict) or data.get("format") != FORMAT:
            raise DQNError(f"{path}: not a pssim DQN weights file")
        try:
            net = MLP.from_dict(data["network"])
            return cls(net, data["k"], data["dtheta_deg"], data["theta_th_deg"], mode, temperature,
                       data.get("provenance"))
        except (KeyError, TypeError) as exc:
            raise DQNError(f"{path}: malformed DQN file ({exc})") from None


def count_params(m: int = 15, hidden: tuple[int, ...] = (64, 64)) -> int:
    sizes = (N_STATES, *hidden, m)
    return int(sum(a * b + b for a, b in zip(sizes[:-1], sizes[1:])))


# -- training -----------------------------------------------------------------------------
def epsilon_at(cfg: DQNConfig, step: int, total: int) -> float:
    frac = min(1.0, step / max(1.0, cfg.eps_decay_fraction * total))
    return cfg.eps_start + frac * (cfg.eps_end - cfg.eps_start)


def train_dqn(scenario: ScenarioConfig, agent: AgentConfig, cfg: DQNConfig = DQNConfig(),
              progress: Callable[[int], None] | None = None, log_path: str | Path | None = None):
    """Train one shared DQN in the point-agent world; returns (controller, per-episode log).

    Episode e starts from the same initial state as PS training episode e of run ``cfg.run`` with
    the same root seed (:func:`pssim.episode.episode_seeds`). ``scenario.steps`` is ignored in
    favour of ``cfg.steps``. The log has one dict per episode: mean reward per agent-step,
    mean TD loss, epsilon at the end, final polarization, seconds.
    """
    from ..kinematic import KinematicWorld

    root = np.random.SeedSequence([cfg.seed, 0xD9] + ([cfg.run] if cfg.run else []))
    net_ss, replay_ss, explore_ss = root.spawn(3)
    learner = DQNLearner(agent.m, cfg, np.random.default_rng(net_ss))
    replay_rng = np.random.default_rng(replay_ss)
    explore_rng = np.random.default_rng(explore_ss)
    buffer = ReplayBuffer(cfg.buffer_size)
    world = KinematicWorld(scenario)
    n, m = scenario.N, agent.m
    turns = np.radians(action_turns_deg(m, agent.dtheta_deg))
    step_length = scenario.v * scenario.dt
    total = cfg.episodes * cfg.steps
    gstep = 0
    log: list[dict[str, float]] = []
    for ep in range(cfg.episodes):
        t0 = time.perf_counter()
        init_ss, _act_ss, noise_ss = episode_seeds(cfg.seed, cfg.run, ep)
        noise_rng = np.random.default_rng(noise_ss)
        obs = world.reset(init_ss)
        def percept(o):
            noise = noise_rng.normal(0.0, agent.sigma_rad, size=(n, 2)) if agent.sigma_rad > 0 else None
            return percept_states(o.positions, o.headings, o.target, agent.k, agent.theta_th_rad, noise)

        states = percept(obs)
        r_sum, losses = 0.0, []
        eps = cfg.eps_start
        for _ in range(cfg.steps):
            eps = epsilon_at(cfg, gstep, total)
            greedy = np.argmax(learner.net.forward(np.eye(N_STATES)), axis=1)[states]
            explore = explore_rng.random(n) < eps
            rand_a = explore_rng.integers(0, m, size=n)
            actions = np.where(explore, rand_a, greedy)
            world.apply_turns(turns[actions])
            new = world.step()
            R = agent_rewards(agent, obs, new, step_length)
            states2 = percept(new)
            buffer.add(states, actions, R, states2)
            r_sum += float(R.sum())
            gstep += 1
            if buffer.size >= max(cfg.warmup, cfg.batch_size) and gstep % cfg.train_every == 0:
                for _u in range(cfg.updates_per_step):
                    losses.append(learner.update(*buffer.sample(replay_rng, cfg.batch_size)))
            obs, states = new, states2
            if progress is not None:
                progress(1)
        row = {"episode": ep + 1, "mean_reward": r_sum / (n * cfg.steps),
               "td_loss": float(np.mean(losses)) if losses else float("nan"), "epsilon": float(eps),
               "final_polarization": polarization(obs.headings), "updates": learner.updates,
               "seconds": time.perf_counter() - t0}
        log.append(row)
        if log_path is not None:
            _write_log(Path(log_path), log)
    ctrl = DQNController(learner.net.copy(), agent.k, agent.dtheta_deg, agent.theta_th_deg,
                         provenance={"dqn_config": _jsonable(asdict(cfg)), "agent": asdict(agent),
                                     "scenario": _jsonable(asdict(scenario)), "n_params": learner.net.n_params})
    return ctrl, log


def _jsonable(d: dict) -> dict:
    return {k: list(v) if isinstance(v, tuple) else v for k, v in d.items()}


def _write_log(path: Path, rows: list[dict]) -> None:
    keys = list(rows[0])
    text = ",".join(keys) + "\n" + "".join(",".join(repr(r[k]) for k in keys) + "\n" for r in rows)
    atomic_write_text(path, text)


__all__ = ["MLP", "Adam", "SGD", "ReplayBuffer", "DQNConfig", "DQNLearner", "DQNController", "DQNError",
           "train_dqn", "count_params", "one_hot", "epsilon_at"]
