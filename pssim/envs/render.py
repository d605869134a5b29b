"""Frames for ``render_mode="rgb_array"``: the renderer contract and a numpy-only fallback.

A renderer is any callable ``renderer(observation) -> frame`` that takes a
:class:`pssim.world.Observation` and returns an (height, width, 3) uint8 RGB array. The
environments call it on the world's current observation. The core ships
:class:`DotRenderer` (numpy only: one square per agent with a heading tick, the target as a
cross), so ``render_mode="rgb_array"`` works with no extra installed. The project's OpenCV
renderer lives in the evaluation layer; it draws BGR, so flip its channels::

    from evaluation.render.topdown import TopDownRenderer
    td = TopDownRenderer(480, 480, view="follow")
    env = SwarmParallelEnv(..., render_mode="rgb_array", renderer=lambda obs: td.render(obs)[:, :, ::-1])
"""

from __future__ import annotations

import numpy as np

from ..world import Observation


class DotRenderer:
    """A top-down frame of the group and the target in plain numpy.

    The view frames the group (its bounding box, at least ``min_span`` world units wide) and
    keeps the target in view when it is within ``target_frame`` times the group's span;
    otherwise the target is marked on the frame's edge in its direction.
    """

    def __init__(self, width: int = 320, height: int = 320, *, min_span: float = 1.0, target_frame: float = 4.0,
                 agent_px: int = 2, background=(242, 242, 238), agent_color=(20, 70, 150),
                 target_color=(220, 40, 40)):
        self.width, self.height = int(width), int(height)
        self.min_span, self.target_frame, self.agent_px = float(min_span), float(target_frame), int(agent_px)
        self.background = np.array(background, np.uint8)
        self.agent_color = np.array(agent_color, np.uint8)
        self.target_color = np.array(target_color, np.uint8)

    def __call__(self, obs: Observation) -> np.ndarray:
        frame = np.empty((self.height, self.width, 3), np.uint8)
        frame[:] = self.background
        p = np.asarray(obs.positions, float)
        target = np.asarray(obs.target, float)
        lo, hi = p.min(axis=0), p.max(axis=0)
        span = max(float(np.max(hi - lo)), self.min_span)
        centre = (lo + hi) / 2
        if np.max(np.abs(target - centre)) <= self.target_frame * span:
            lo, hi = np.minimum(lo, target), np.maximum(hi, target)
            span, centre = max(float(np.max(hi - lo)), self.min_span), (lo + hi) / 2
        scale = 0.85 * min(self.width, self.height) / span  # pixels per world unit

        def pixels(q: np.ndarray) -> np.ndarray:
            x = self.width / 2 + scale * (q[..., 0] - centre[0])
            y = self.height / 2 - scale * (q[..., 1] - centre[1])
            return np.stack([x, y], axis=-1)

        r = self.agent_px
        tip = pixels(p + np.asarray(obs.headings, float) * (3 * r / scale))
        self._dots(frame, pixels(p), r, self.agent_color)
        self._dots(frame, tip, 0, self.agent_color)
        tp = pixels(target)
        half = np.array([self.width / 2, self.height / 2])
        off = np.abs(tp - half) / (half - 4)
        if np.max(off) > 1:  # off screen: mark the edge towards it
            tp = half + (tp - half) / np.max(off)
        tx, ty = int(round(tp[0])), int(round(tp[1]))
        for d in range(-4, 5):
            for x, y in ((tx + d, ty), (tx, ty + d)):
                if 0 <= x < self.width and 0 <= y < self.height:
                    frame[y, x] = self.target_color
        return frame

    def _dots(self, frame: np.ndarray, px: np.ndarray, r: int, color: np.ndarray) -> None:
        c = np.round(px).astype(np.int64)
        for dy in range(-r, r + 1):
            for dx in range(-r, r + 1):
                x, y = c[:, 0] + dx, c[:, 1] + dy
                ok = (x >= 0) & (x < self.width) & (y >= 0) & (y < self.height)
                frame[y[ok], x[ok]] = color
