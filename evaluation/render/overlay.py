"""OpenCV overlays drawn on every frame, whatever drew the scene underneath.

An :class:`Overlay` is given the frame, the observation and a *projector*, a function mapping
ground points (n, 2) in world units to pixels (n, 2) plus a mask of the points that can be
drawn. The 2D renderer passes its affine map, the PyBullet renderer the camera's perspective
projection, so the same code draws on both:

- a text panel: time, step, polarization, elongation ratio (and any extra lines);
- the bounding box aligned with the group's mean heading (the box whose length over width is
  the elongation ratio, :func:`pssim.metrics.aligned_box`);
- the target and its arrival circle, or an arrow at the frame's edge when it is off screen;
- fading trails: the last ``trail_length`` frames of every agent, older parts fainter.

Colours are BGR.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass
from typing import Callable

import numpy as np

from pssim.metrics import aligned_box, elongation, polarization
from pssim.world import Observation

from ._deps import require_cv2

Projector = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]


@dataclass(frozen=True)
class OverlayStyle:
    trail: tuple[int, int, int] = (255, 170, 60)
    box: tuple[int, int, int] = (0, 215, 255)
    target: tuple[int, int, int] = (40, 40, 230)
    text: tuple[int, int, int] = (255, 255, 255)
    panel: tuple[int, int, int] = (30, 30, 30)
    panel_alpha: float = 0.55


def group_metrics(obs: Observation, direction: np.ndarray | None = None) -> dict[str, float]:
    """Polarization and elongation ratio of one observation (the overlay's numbers).

    ``direction`` is the direction of motion for the elongation box; as in
    :func:`pssim.rollout.rollout` it is the centroid's last displacement, falling back to the
    mean heading.
    """
    if direction is None or not np.any(direction):
        direction = obs.headings.mean(axis=0)
    return {"polarization": polarization(obs.headings), "elongation": elongation(obs.positions, direction)}


class Overlay:
    """Draws the overlays; keeps the trail history between frames (one Overlay per video).

    Args:
        trail_length: frames of history per agent (0 = no trails).
        trail_buckets: how many fading levels the trail is drawn in.
        arrival_radius: radius of the target circle, world units (0 = marker only).
        time_unit: appended to the time ("s" for a physical run).
        dt: world time per control step.
        label: first line of the text panel (e.g. "PyBullet: 20 e-puck").
        show: which parts to draw, a subset of {"text", "box", "target", "trails"}.
    """

    PARTS = ("text", "box", "target", "trails")

    def __init__(self, *, trail_length: int = 40, trail_buckets: int = 4, arrival_radius: float = 0.0,
                 time_unit: str = "", dt: float = 1.0, label: str = "", steps: int | None = None,
                 show: tuple[str, ...] = PARTS, style: OverlayStyle = OverlayStyle()):
        self.cv2 = require_cv2()
        self.trail_length = max(int(trail_length), 0)
        self.trail_buckets = max(int(trail_buckets), 1)
        self.arrival_radius = arrival_radius
        self.time_unit, self.dt, self.label, self.steps = time_unit, dt, label, steps
        self.show = set(show)
        self.style = style
        self._trail: deque[np.ndarray] = deque(maxlen=self.trail_length + 1)
        self._centroids: deque[tuple[int, np.ndarray]] = deque(maxlen=2)
        self.last_metrics: dict[str, float] = {}

    def reset(self) -> None:
        self._trail.clear()
        self._centroids.clear()

    def observe(self, obs: Observation) -> None:
        """Note the centroid of a step (a recorder calls this every step, drawn or not, so that
        the box follows the same one-step direction of motion as the rollout's metrics)."""
        if self._centroids and self._centroids[-1][0] == obs.t:
            return
        self._centroids.append((obs.t, obs.positions.mean(axis=0)))

    def motion_direction(self, obs: Observation) -> np.ndarray:
        self.observe(obs)
        if len(self._centroids) == 2:
            d = self._centroids[1][1] - self._centroids[0][1]
            if np.any(d):
                return d
        return obs.headings.mean(axis=0)

    def draw(self, frame: np.ndarray, obs: Observation, project: Projector,
             extra_lines: tuple[str, ...] = ()) -> np.ndarray:
        """Draw everything on ``frame`` in place (and return it)."""
        self.draw_under(frame, obs, project)
        return self.draw_over(frame, obs, project, extra_lines)

    def draw_under(self, frame: np.ndarray, obs: Observation, project: Projector) -> np.ndarray:
        """Record this frame's positions and draw the trails (a renderer that draws its own
        agents calls this first, so that trails lie under the agents)."""
        if self.trail_length:
            self._trail.append(np.array(obs.positions, dtype=np.float64))
        if "trails" in self.show and len(self._trail) > 1:
            self._draw_trails(frame, project)
        return frame

    def draw_over(self, frame: np.ndarray, obs: Observation, project: Projector,
                  extra_lines: tuple[str, ...] = ()) -> np.ndarray:
        """The box, the target and the text panel."""
        direction = self.motion_direction(obs)
        metrics = group_metrics(obs, direction)
        self.last_metrics = metrics
        if "box" in self.show:
            _, _, corners = aligned_box(obs.positions, direction)
            px, ok = project(corners)
            if ok.all():
                self.cv2.polylines(frame, [np.round(px).astype(np.int32)], True, self.style.box,
                                   max(1, frame.shape[0] // 360), self.cv2.LINE_AA)
        if "target" in self.show:
            self._draw_target(frame, np.asarray(obs.target, float), project)
        if "text" in self.show:
            t = obs.t * self.dt
            step = f"step {obs.t}" + (f"/{self.steps}" if self.steps else "")
            lines = ([self.label] if self.label else []) + [
                f"t = {t:.1f} {self.time_unit}".rstrip() + f"   {step}",
                f"polarization {metrics['polarization']:.3f}",
                f"elongation   {metrics['elongation']:.2f}",
                *extra_lines,
            ]
            self.text_panel(frame, lines)
        return frame

    # -- parts ---------------------------------------------------------------------------
    def _draw_trails(self, frame: np.ndarray, project: Projector) -> None:
        cv2 = self.cv2
        hist = np.stack(self._trail)  # (L, N, 2), oldest first
        px, ok = project(hist)
        keep = ok.all(axis=0)
        if not keep.any():
            return
        pts = np.round(px[:, keep]).astype(np.int32).transpose(1, 0, 2)  # (N, L, 2)
        length = pts.shape[1]
        edges = np.linspace(0, length - 1, min(self.trail_buckets, length - 1) + 1).round().astype(int)
        thick = max(1, frame.shape[0] // 480)
        nb = len(edges) - 1
        for b in range(nb):
            seg = np.ascontiguousarray(pts[:, edges[b]:edges[b + 1] + 1])
            if seg.shape[1] < 2:
                continue
            alpha = (b + 1) / nb  # oldest faintest, newest opaque
            if alpha >= 0.999:
                cv2.polylines(frame, list(seg), False, self.style.trail, thick, cv2.LINE_AA)
            else:
                layer = frame.copy()
                cv2.polylines(layer, list(seg), False, self.style.trail, thick, cv2.LINE_AA)
                cv2.addWeighted(layer, alpha, frame, 1 - alpha, 0, dst=frame)

    def _draw_target(self, frame: np.ndarray, target: np.ndarray, project: Projector) -> None:
        cv2 = self.cv2
        h, w = frame.shape[:2]
        col = self.style.target
        thick = max(1, h // 300)
        (tp,), (ok,) = project(target[None, :])
        on_screen = ok and 0 <= tp[0] < w and 0 <= tp[1] < h
        if on_screen:
            if self.arrival_radius > 0:
                ang = np.linspace(0, 2 * np.pi, 33)[:-1]
                ring = target + self.arrival_radius * np.column_stack([np.cos(ang), np.sin(ang)])
                rp, rok = project(ring)
                if rok.all():
                    cv2.polylines(frame, [np.round(rp).astype(np.int32)], True, col, thick, cv2.LINE_AA)
            c = tuple(int(round(v)) for v in tp)
            s = max(6, h // 60)
            cv2.drawMarker(frame, c, col, cv2.MARKER_CROSS, 2 * s, thick + 1, cv2.LINE_AA)
            cv2.putText(frame, "target", (c[0] + s, c[1] - s), cv2.FONT_HERSHEY_SIMPLEX, h / 1200, col,
                        thick, cv2.LINE_AA)
            return
        # off screen (or behind the camera): an arrow at the border pointing to it
        centre = np.array([w / 2, h / 2])
        if ok:
            d = tp - centre
        else:  # behind: flip the direction
            d = -(tp - centre)
        if not np.any(d):
            return
        d = d / np.linalg.norm(d)
        scale = min((w / 2 - 25) / max(abs(d[0]), 1e-9), (h / 2 - 25) / max(abs(d[1]), 1e-9))
        tip = centre + d * scale
        tail = tip - d * max(30, h // 12)
        cv2.arrowedLine(frame, tuple(int(v) for v in tail), tuple(int(v) for v in tip), col, thick + 1,
                        cv2.LINE_AA, tipLength=0.35)
        cv2.putText(frame, "target", tuple(int(v) for v in tail - d * 12 + [-20, 0]),
                    cv2.FONT_HERSHEY_SIMPLEX, h / 1200, col, thick, cv2.LINE_AA)

    def text_panel(self, frame: np.ndarray, lines: list[str], corner: str = "tl") -> None:
        """A semi-transparent panel of text lines in a corner."""
        cv2 = self.cv2
        h = frame.shape[0]
        scale = max(0.35, h / 960)
        thick = 1 if h < 700 else 2
        font = cv2.FONT_HERSHEY_SIMPLEX
        sizes = [cv2.getTextSize(s, font, scale, thick)[0] for s in lines]
        lh = max(s[1] for s in sizes) + int(8 * scale + 4)
        pw = max(s[0] for s in sizes) + 16
        ph = lh * len(lines) + 8
        x0 = 6 if corner.endswith("l") else frame.shape[1] - pw - 6
        y0 = 6
        x1, y1 = min(x0 + pw, frame.shape[1]), min(y0 + ph, frame.shape[0])
        roi = frame[y0:y1, x0:x1]
        panel = np.empty_like(roi)
        panel[:] = self.style.panel
        cv2.addWeighted(panel, self.style.panel_alpha, roi, 1 - self.style.panel_alpha, 0, dst=roi)
        for i, s in enumerate(lines):
            cv2.putText(frame, s, (x0 + 8, y0 + 4 + lh * (i + 1) - int(4 * scale + 2)), font, scale,
                        self.style.text, thick, cv2.LINE_AA)
