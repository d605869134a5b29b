"""What both environment views share: the spaces, one agent's observation, rendering."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from ..world import Observation
from ._deps import spaces
from .render import DotRenderer
from .task import N_STATES, EnvError, Percept, SwarmTask

RENDER_MODES = ("rgb_array",)
Renderer = Callable[[Observation], np.ndarray]


def observation_space(angles: bool) -> spaces.Space:
    """Discrete(9) percept states, or with ``angles`` a Dict of the state and the two raw angles."""
    state = spaces.Discrete(N_STATES)
    if not angles:
        return state
    return spaces.Dict({"state": state,
                        "angles": spaces.Box(low=-np.pi, high=np.pi, shape=(2,), dtype=np.float32)})


#: the largest float32: the state space's bound (finite, so PettingZoo's checks do not warn of infinity)
_F32_MAX = float(np.finfo(np.float32).max)


def state_space(n: int) -> spaces.Box:
    """The global state of :func:`global_state`: ``4 n + 2`` float32 numbers."""
    low = np.full(4 * n + 2, -_F32_MAX, dtype=np.float32)
    high = np.full(4 * n + 2, _F32_MAX, dtype=np.float32)
    low[2 * n:4 * n], high[2 * n:4 * n] = -1.0, 1.0  # the headings are unit vectors
    return spaces.Box(low=low, high=high, dtype=np.float32)


def global_state(task: SwarmTask) -> np.ndarray:
    """The world's state as one float32 vector (PettingZoo's ``state()``, for centralised
    training): every agent's position (x0, y0, x1, y1, ...; world units), every heading as a
    unit vector (cos, sin per agent), then the target's position."""
    obs = task.observation
    if obs is None:
        raise EnvError("call reset() before state()")
    x = np.concatenate([np.asarray(obs.positions, np.float64).ravel(),
                        np.asarray(obs.headings, np.float64).ravel(), np.asarray(obs.target, np.float64).ravel()])
    n = task.n
    x[2 * n:4 * n] = np.clip(x[2 * n:4 * n], -1.0, 1.0)  # a unit vector's rounding never leaves the space
    return np.clip(x, -_F32_MAX, _F32_MAX).astype(np.float32)


def agent_observation(percept: Percept, i: int):
    """Agent i's observation: a new object every call (callers may keep and modify it)."""
    state = np.int64(percept.states[i])
    if percept.angles is None:
        return state
    return {"state": state, "angles": percept.angles[i].astype(np.float32)}


class Rendering:
    """``render_mode`` and ``renderer`` checked once; :meth:`frame` draws the task's observation."""

    def _init_render(self, render_mode: str | None, renderer: Renderer | None) -> None:
        if render_mode is not None and render_mode not in RENDER_MODES:
            raise EnvError(f"render_mode must be None or one of {', '.join(RENDER_MODES)}, got {render_mode!r}")
        if renderer is not None and not callable(renderer):
            raise EnvError(f"renderer must be a callable(observation) -> (H, W, 3) uint8 array, got "
                           f"{type(renderer).__name__}")
        self.render_mode = render_mode
        self._renderer = renderer if renderer is not None or render_mode is None else DotRenderer()

    def _frame(self, task: SwarmTask) -> np.ndarray | None:
        if self.render_mode is None:
            return None
        if task.observation is None:
            raise EnvError("call reset() before render()")
        frame = np.asarray(self._renderer(task.observation))
        if frame.ndim != 3 or frame.shape[2] != 3 or frame.dtype != np.uint8:
            raise EnvError(f"the renderer must return an (H, W, 3) uint8 RGB array, got shape {frame.shape} "
                           f"and dtype {frame.dtype}")
        return np.ascontiguousarray(frame)
