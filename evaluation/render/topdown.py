"""A top-down 2D renderer of any world's observation, drawn with OpenCV.

Meant for the point-agent world (evaluation and training videos, thousands of agents): every
agent is a small triangle pointing along its heading, all drawn with one ``fillPoly`` call;
a world grid with a scale bar shows motion even when the view follows the group. The same
:class:`~evaluation.render.overlay.Overlay` as on PyBullet frames is drawn on top.

Views: ``fixed`` (the default) frames the whole run once (:func:`~evaluation.render.camera.run_extent`,
north up) and keeps that scale; ``follow`` and ``topdown`` follow and frame the group (north
up), ``chase`` follows and turns so that the group's smoothed heading points up the screen.
With ``grid_step`` the grid and the scale bar keep one length for the whole video whatever the
zoom (the side-by-side uses the PyBullet ground's checker square, so both panels share it).
"""

from __future__ import annotations

import math

import numpy as np

from pssim.world import Observation

from ._deps import require_cv2
from .camera import DEFAULT_VIEW, GroupTracker, check_view, run_extent
from .overlay import Overlay


def _nice_step(span: float, target_lines: int = 8) -> float:
    raw = span / max(target_lines, 1)
    if raw <= 0 or not math.isfinite(raw):
        return 1.0
    e = 10 ** math.floor(math.log10(raw))
    for m in (1, 2, 5, 10):
        if m * e >= raw:
            return m * e
    return 10 * e


class TopDownRenderer:
    """Renders observations as (height, width, 3) BGR frames.

    Args:
        width, height: frame size in pixels.
        view: one of ``follow``, ``fixed``, ``topdown``, ``chase``.
        agent_radius: drawn size of an agent in world units (a robot's footprint); agents are
            never drawn smaller than ``min_agent_px`` pixels.
        min_radius: smallest group radius framed, world units.
        overlay: the overlay to draw (None for none).
        length_unit: shown on the scale bar ("m" for robots).
        grid_step: grid spacing, world units, fixed for the video (None: chosen from the first
            frame's scale, then kept).
        scale_length: length of the scale bar, world units, fixed for the video (None: the grid step).
    """

    def __init__(self, width: int, height: int, *, view: str = DEFAULT_VIEW, agent_radius: float = 0.0,
                 min_radius: float = 0.0, overlay: Overlay | None = None, margin: float = 1.1,
                 min_agent_px: float = 4.0, length_unit: str = "", grid_step: float | None = None,
                 scale_length: float | None = None,
                 background=(242, 242, 238), grid_color=(215, 215, 210), agent_color=(150, 70, 20),
                 ghost_color=(40, 140, 40)):
        self.cv2 = require_cv2()
        self.width, self.height = int(width), int(height)
        self.view = check_view(view)
        self.agent_radius, self.min_agent_px = agent_radius, min_agent_px
        self.overlay = overlay
        self.margin = margin
        self.length_unit = length_unit
        self.background, self.grid_color = background, grid_color
        self.agent_color, self.ghost_color = agent_color, ghost_color
        self.tracker = GroupTracker(min_radius=min_radius)
        self._fixed: tuple[np.ndarray, float] | None = None
        self.center = np.zeros(2)
        self.scale = 1.0  # pixels per world unit
        self.up = np.array([0.0, 1.0])  # world direction drawn upwards
        self.grid_step = grid_step
        self.scale_length = scale_length
        self.scale_bar_box: tuple[int, int, int, int] | None = None

    # -- view ------------------------------------------------------------------------------
    def _update_view(self, obs: Observation, extra_points: np.ndarray | None = None) -> None:
        half_px = min(self.width, self.height) / 2
        if self.view == "fixed":
            if self._fixed is None:
                c, r = run_extent(obs.positions, obs.target, self.tracker.min_radius)
                # r is the region's circle; its square box (half side r / sqrt 2) is what must fit
                self._fixed = (c, half_px / (self.margin * r / math.sqrt(2)))
            self.center, self.scale = self._fixed
            return
        pts = obs.positions if extra_points is None or not len(extra_points) else np.vstack([obs.positions,
                                                                                             extra_points])
        self.tracker.update(obs.t, pts, obs.headings)
        self.center = self.tracker.center
        self.scale = half_px / (self.margin * max(self.tracker.radius, 1e-9))
        self.up = self.tracker.heading if self.view == "chase" else np.array([0.0, 1.0])

    def project(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """World ground points (..., 2) to pixels (..., 2); all points are drawable."""
        p = np.asarray(points, float) - self.center
        ux, uy = self.up  # screen-up direction; screen-right is up rotated clockwise
        right = p[..., 0] * uy - p[..., 1] * ux
        upc = p[..., 0] * ux + p[..., 1] * uy
        px = np.stack([self.width / 2 + self.scale * right, self.height / 2 - self.scale * upc], axis=-1)
        return px, np.ones(px.shape[:-1], dtype=bool)

    # -- drawing -------------------------------------------------------------------------
    def _draw_grid(self, frame: np.ndarray) -> None:
        cv2 = self.cv2
        span = max(self.width, self.height) / self.scale * 1.5
        if self.grid_step is None:  # chosen once, so the scale bar never changes length
            self.grid_step = _nice_step(span / 1.5, 8)
        step = self.grid_step
        c = self.center
        k0 = math.floor((c[0] - span) / step)
        k1 = math.ceil((c[0] + span) / step)
        j0 = math.floor((c[1] - span) / step)
        j1 = math.ceil((c[1] + span) / step)
        if (k1 - k0) + (j1 - j0) > 400:  # degenerate scale: skip
            return
        xs = np.arange(k0, k1 + 1) * step
        ys = np.arange(j0, j1 + 1) * step
        segs = [np.array([[x, ys[0]], [x, ys[-1]]]) for x in xs] + [np.array([[xs[0], y], [xs[-1], y]]) for y in ys]
        px, _ = self.project(np.stack(segs))
        cv2.polylines(frame, list(np.round(px).astype(np.int32)), False, self.grid_color, 1, cv2.LINE_AA)
        # scale bar, bottom right: the grid step (constant), its pixel length following the zoom
        self.scale_bar_box = None
        length = self.scale_length or step
        bar_px = int(round(length * self.scale))
        if 4 < bar_px < self.width // 2:
            y = self.height - 14
            x1 = self.width - 14
            col = (40, 40, 40)
            cv2.line(frame, (x1 - bar_px, y), (x1, y), col, 2)
            for x in (x1 - bar_px, x1):
                cv2.line(frame, (x, y - 4), (x, y + 4), col, 1)
            label = f"{length:g} {self.length_unit}".strip()
            fs = max(0.4, self.height / 1100)
            (tw, th), _ = cv2.getTextSize(label, cv2.FONT_HERSHEY_SIMPLEX, fs, 1)
            cv2.putText(frame, label, (x1 - tw, y - 8), cv2.FONT_HERSHEY_SIMPLEX, fs, col, 1, cv2.LINE_AA)
            self.scale_bar_box = (x1 - max(bar_px, tw) - 2, y - 8 - th - 2, x1 + 2, y + 6)

    def _agent_triangles(self, positions: np.ndarray, headings: np.ndarray) -> np.ndarray:
        size = max(self.agent_radius * self.scale, self.min_agent_px)
        c, _ = self.project(positions)
        hx, hy = headings[:, 0], headings[:, 1]
        ux, uy = self.up
        # heading in screen coordinates (x right, y down)
        sx = hx * uy - hy * ux
        sy = -(hx * ux + hy * uy)
        nose = c + 1.6 * size * np.column_stack([sx, sy])
        perp = np.column_stack([-sy, sx])
        back = c - 0.8 * size * np.column_stack([sx, sy])
        left = back + size * perp
        right = back - size * perp
        return np.round(np.stack([nose, left, right], axis=1)).astype(np.int32)

    def render(self, obs: Observation, *, ghosts: np.ndarray | None = None, extra_lines: tuple[str, ...] = (),
               update_view: bool = True) -> np.ndarray:
        """One frame. ``ghosts`` (M, 2) are extra positions drawn as rings (e.g. the robots
        of the physical run over their point-agent twin); the view frames them too."""
        cv2 = self.cv2
        if update_view:
            self._update_view(obs, None if ghosts is None else np.asarray(ghosts, float))
        frame = np.empty((self.height, self.width, 3), np.uint8)
        frame[:] = self.background
        self._draw_grid(frame)
        if self.overlay is not None:
            self.overlay.draw_under(frame, obs, self.project)
        if ghosts is not None and len(ghosts):
            gp, _ = self.project(np.asarray(ghosts, float))
            r = int(max(self.agent_radius * self.scale, self.min_agent_px))
            for p in np.round(gp).astype(np.int32):
                cv2.circle(frame, (int(p[0]), int(p[1])), r, self.ghost_color, 1, cv2.LINE_AA)
        tris = self._agent_triangles(np.asarray(obs.positions, float), np.asarray(obs.headings, float))
        cv2.fillPoly(frame, list(tris), self.agent_color, cv2.LINE_AA if len(tris) < 2000 else cv2.LINE_8)
        if self.overlay is not None:
            self.overlay.draw_over(frame, obs, self.project, extra_lines,
                                   reserved=() if self.scale_bar_box is None else (self.scale_bar_box,))
        return frame
