"""Recorders: observers of a rollout that render every k-th step and hand frames to sinks.

Rendering stays out of the worlds' ``step``: :func:`pssim.rollout.rollout` calls the
observers' ``on_reset``/``on_step``/``on_close`` and a :class:`RenderRecorder` renders the
world's current state when the step is one to show (Gymnasium's ``RecordVideo`` wrapper is the
model). A *sink* is any callable ``sink(frame, obs)``: a :class:`VideoWriter`'s ``write`` via
:class:`VideoSink`. A :class:`SideBySideRenderer` puts a point-agent twin recorded beforehand
by a :class:`StateRecorder` next to the physical world at the same control step, both panels
at one map scale.
"""

from __future__ import annotations

import bisect
import time
from typing import Any, Callable, Protocol

import numpy as np

from pssim.world import Observation, World

from .topdown import TopDownRenderer
from .video import VideoWriter


class FrameRenderer(Protocol):
    overlay: Any

    def render(self, obs: Observation, extra_lines: tuple[str, ...] = ()) -> np.ndarray: ...


Sink = Callable[[np.ndarray, Observation], None]


class VideoSink:
    """Writes frames into a :class:`VideoWriter`."""

    def __init__(self, writer: VideoWriter):
        self.writer = writer

    def __call__(self, frame: np.ndarray, obs: Observation) -> None:
        self.writer.write(frame)


class StateRecorder:
    """Keeps the observation of every k-th step (the twin's side of a side-by-side video)."""

    def __init__(self, every: int = 1):
        self.every = max(int(every), 1)
        self.steps: list[int] = []
        self.states: list[Observation] = []

    def on_reset(self, world: World, obs: Observation) -> None:
        self.steps.clear()
        self.states.clear()
        self._keep(obs)

    def on_step(self, world: World, obs: Observation, states=None, actions=None) -> None:
        if obs.t % self.every == 0:
            self._keep(obs)

    def _keep(self, obs: Observation) -> None:
        self.steps.append(obs.t)
        self.states.append(obs)

    def at(self, t: int) -> Observation:
        """The kept observation at step t, or the last one before it (time alignment)."""
        if not self.states:
            raise LookupError("no states recorded")
        i = bisect.bisect_right(self.steps, t) - 1
        return self.states[max(i, 0)]


class RenderRecorder:
    """Renders steps 0, k, 2k, ... of a rollout and passes each frame to the sinks.

    Args:
        make_renderer: ``make_renderer(world, obs)`` -> renderer with ``render(obs)``, called at
            reset (so a PyBullet renderer can attach to the world's client).
        sinks: callables ``sink(frame, obs)``.
        every: render every k-th control step.
        extra_lines: ``extra_lines(world, obs)`` -> lines appended to the text panel.

    ``render_seconds`` and ``frames`` are kept for the benchmark and the reports.
    """

    def __init__(self, make_renderer: Callable[[World, Observation], FrameRenderer], sinks: list[Sink], *,
                 every: int = 1, extra_lines: Callable[[World, Observation], tuple[str, ...]] | None = None):
        self.make_renderer = make_renderer
        self.sinks = list(sinks)
        self.every = max(int(every), 1)
        self.extra_lines = extra_lines
        self.renderer: FrameRenderer | None = None
        self.render_seconds = 0.0
        self.frames = 0

    def on_reset(self, world: World, obs: Observation) -> None:
        if self.renderer is None:
            self.renderer = self.make_renderer(world, obs)
        elif getattr(self.renderer, "overlay", None) is not None:
            self.renderer.overlay.reset()
        self._show(world, obs)

    def on_step(self, world: World, obs: Observation, states=None, actions=None) -> None:
        ov = getattr(self.renderer, "overlay", None)
        if ov is not None:
            ov.observe(obs)
        if obs.t % self.every == 0:
            self._show(world, obs)

    def on_close(self, world: World) -> None:
        close = getattr(self.renderer, "close", None)
        if close is not None:
            close()

    def _show(self, world: World, obs: Observation) -> None:
        t0 = time.perf_counter()
        extra = self.extra_lines(world, obs) if self.extra_lines else ()
        frame = self.renderer.render(obs, extra_lines=extra)
        self.render_seconds += time.perf_counter() - t0
        self.frames += 1
        for sink in self.sinks:
            sink(frame, obs)


class SideBySideRenderer:
    """Left: the point-agent twin at the same control step (the robots as rings over it);
    right: the physical world drawn through a map camera that reads the twin panel's view.

    The twin panel is drawn first, which fixes (or moves) its view for this frame; the right
    renderer's camera (a :class:`~evaluation.render.camera.MapCamera` on ``twin_renderer``)
    then films the world straight down with an orthographic projection at the same centre,
    scale and orientation, so both panels map every world point to the same pixel.

    Args:
        twin: the twin's kept states (a :class:`StateRecorder` filled by a rollout of the
            point-agent world with the same scenario and seed).
        twin_renderer: draws the twin's panel.
        right: renders the physical world's panel (``render(obs, extra_lines)``, same height),
            e.g. a :class:`~evaluation.render.pybullet_camera.PyBulletRenderer` with a map camera.
        show_ghosts: draw the physical run's positions as rings over the twin.

    ``overlay`` is the right panel's (the recorder feeds it every step); the twin's overlay is
    fed the twin's state of every drawn frame.
    """

    def __init__(self, twin: StateRecorder, twin_renderer: TopDownRenderer, right: FrameRenderer, *,
                 show_ghosts: bool = True):
        self.twin, self.twin_renderer, self.right = twin, twin_renderer, right
        self.show_ghosts = show_ghosts

    @property
    def overlay(self):
        return self.right.overlay

    def render(self, obs: Observation, extra_lines: tuple[str, ...] = ()) -> np.ndarray:
        twin_obs = self.twin.at(obs.t)
        ov = self.twin_renderer.overlay
        if ov is not None:
            ov.observe(twin_obs)
        left = self.twin_renderer.render(twin_obs, ghosts=obs.positions if self.show_ghosts else None)
        right = self.right.render(obs, extra_lines=extra_lines)
        if right.shape[0] != left.shape[0]:
            raise ValueError(f"side-by-side panels differ in height: {left.shape[0]} and {right.shape[0]} px")
        both = np.concatenate([left, right], axis=1)
        both[:, left.shape[1] - 1:left.shape[1] + 1] = 255  # a thin divider
        return both

    def close(self) -> None:
        close = getattr(self.right, "close", None)
        if close is not None:
            close()
