"""OpenCV overlays drawn on every frame, whatever drew the scene underneath.

An :class:`Overlay` is given the frame, the observation and a *projector*, a function mapping
ground points (n, 2) in world units to pixels (n, 2) plus a mask of the points that can be
drawn. The 2D renderer passes its affine map, the PyBullet renderer the camera's perspective
projection, so the same code draws on both:

- a text panel: time, step, polarization, elongation ratio (and any extra lines);
- the bounding box aligned with the group's mean heading (the box whose length over width is
  the elongation ratio, :func:`pssim.model.aligned_box`);
- the target and its arrival circle, or an arrow at the frame's edge when it is off screen;
- fading trails: the last ``trail_length`` frames of every agent, older parts fainter;
- optional heading arrows scaled to the robots' bodies (``heading_radius``), for frames whose
  robots do not show their front (the PyBullet e-puck is a plain cylinder);
- a legend of what the marks mean, in the corner with the fewest agents, and an optional
  scale bar of a fixed world length (``scale_bar``) on the ground near the bottom-right corner.

Labels keep off each other and off the agents: the target's label goes on the side away from
the group's centroid (outside the arrival ring), trying other sides when that box would cover
the text panel, the legend, the scale bar or agents. Colours are BGR.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass
from typing import Callable

import numpy as np

from pssim.model import aligned_box, elongation, polarization
from pssim.world import Observation

from ._deps import require_cv2

Projector = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]


@dataclass(frozen=True)
class OverlayStyle:
    trail: tuple[int, int, int] = (255, 170, 60)
    # a dark gold, not a light yellow: a 1-px line of (0, 215, 255) on the light ground differs from it
    # almost only in colour, which H.264's 4:2:0 halves and quantises coarsely, so at CRF 23 the box of
    # an earlier frame stayed behind as a faint orange rectangle where the box had moved on (measured on
    # the demo's side-by-side); this colour is also darker than the ground, so it is coded and erased
    box: tuple[int, int, int] = (0, 170, 230)
    target: tuple[int, int, int] = (40, 40, 230)
    text: tuple[int, int, int] = (255, 255, 255)
    panel: tuple[int, int, int] = (30, 30, 30)
    panel_alpha: float = 0.55
    heading: tuple[int, int, int] = (200, 0, 200)
    ghost: tuple[int, int, int] = (40, 140, 40)
    agent: tuple[int, int, int] = (150, 70, 20)
    scale: tuple[int, int, int] = (40, 40, 40)


Rect = tuple[int, int, int, int]  # x0, y0, x1, y1


def _overlap(a: Rect, b: Rect) -> bool:
    return a[0] < b[2] and b[0] < a[2] and a[1] < b[3] and b[1] < a[3]


def _inside(points: np.ndarray, r: Rect, pad: float = 0.0) -> int:
    if not len(points):
        return 0
    x, y = points[:, 0], points[:, 1]
    return int(((x >= r[0] - pad) & (x <= r[2] + pad) & (y >= r[1] - pad) & (y <= r[3] + pad)).sum())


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
        show: which parts to draw, a subset of {"text", "box", "target", "trails", "legend"}.
        heading_radius: body radius (world units) of the heading arrows drawn over every agent
            (0 = none); an arrow runs from the centre to one radius beyond the front, at least
            ``min_heading_px`` pixels long. ``heading_height`` lifts it onto the body's top
            (3D projectors only).
        agent_mark: what marks an agent in the legend: "triangle" (2D renderer) or "arrow".
        ghosts: the legend also explains rings as the PyBullet robots (side-by-side twin panel).
        scale_bar: (length, unit) of a ground scale bar, world units, fixed for the video (drawn
            by the overlay for 3D frames; the 2D renderer draws its own and passes its box).
    """

    PARTS = ("text", "box", "target", "trails", "legend")

    def __init__(self, *, trail_length: int = 40, trail_buckets: int = 4, arrival_radius: float = 0.0,
                 time_unit: str = "", dt: float = 1.0, label: str = "", steps: int | None = None,
                 show: tuple[str, ...] = PARTS, style: OverlayStyle = OverlayStyle(),
                 heading_radius: float = 0.0, heading_height: float = 0.0, min_heading_px: float = 12.0,
                 agent_mark: str = "triangle", ghosts: bool = False,
                 scale_bar: tuple[float, str] | None = None):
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
        self.heading_radius, self.heading_height, self.min_heading_px = heading_radius, heading_height, min_heading_px
        self.agent_mark, self.ghosts, self.scale_bar = agent_mark, ghosts, scale_bar
        self._legend: tuple[np.ndarray, np.ndarray] | None = None  # cached (image, alpha mask)
        self._legend_corner: str | None = None
        self.last_boxes: dict[str, Rect] = {}  # where the text boxes went on the last frame (tests)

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
                  extra_lines: tuple[str, ...] = (), reserved: tuple[Rect, ...] = ()) -> np.ndarray:
        """Heading arrows, the box, the target, the text panel, the legend and the scale bar.

        ``reserved``: boxes already used by the caller (e.g. the 2D renderer's scale bar) that
        labels must keep off."""
        direction = self.motion_direction(obs)
        metrics = group_metrics(obs, direction)
        self.last_metrics = metrics
        boxes: dict[str, Rect] = {f"reserved{i}": tuple(r) for i, r in enumerate(reserved)}
        apx, aok = project(np.asarray(obs.positions, float))
        agents_px = apx[aok]
        if self.heading_radius > 0:
            self._draw_headings(frame, obs, project)
        if "box" in self.show:
            _, _, corners = aligned_box(obs.positions, direction)
            px, ok = project(corners)
            if ok.all():
                self.cv2.polylines(frame, [np.round(px).astype(np.int32)], True, self.style.box,
                                   max(1, frame.shape[0] // 360), self.cv2.LINE_AA)
        if self.scale_bar is not None:
            r = self._draw_scale_bar(frame, project)
            if r is not None:
                boxes["scale"] = r
        if "text" in self.show:
            t = obs.t * self.dt
            step = f"step {obs.t}" + (f"/{self.steps}" if self.steps else "")
            lines = ([self.label] if self.label else []) + [
                f"t = {t:.1f} {self.time_unit}".rstrip() + f"   {step}",
                f"polarization {metrics['polarization']:.3f}",
                f"elongation   {metrics['elongation']:.2f}",
                *extra_lines,
            ]
            boxes["text"] = self.text_panel(frame, lines)
        if "legend" in self.show:
            boxes["legend"] = self._draw_legend(frame, agents_px, project, np.asarray(obs.target, float), boxes)
        if "target" in self.show:
            label = self._draw_target(frame, np.asarray(obs.target, float), project, agents_px, boxes)
            if label is not None:
                boxes["target"] = label
        self.last_boxes = boxes
        return frame

    # -- label placement -------------------------------------------------------------------
    def _place(self, frame: np.ndarray, anchor: np.ndarray, prefer: np.ndarray, size: tuple[int, int],
               gap: float, agents_px: np.ndarray, boxes: dict[str, Rect]) -> Rect:
        """A text box of ``size`` next to ``anchor``: on the side ``prefer`` if it is free, else
        the free side closest to it (free of other boxes, then of agents), kept inside the frame."""
        h, w = frame.shape[:2]
        tw, th = size
        n = float(np.linalg.norm(prefer))
        base = math.atan2(prefer[1], prefer[0]) if n > 0 else -math.pi / 4
        best, best_score = None, None
        for i, off in enumerate((0, 45, -45, 90, -90, 135, -135, 180)):
            a = base + math.radians(off)
            d = np.array([math.cos(a), math.sin(a)])
            c = anchor + d * (gap + 0.5 * (abs(d[0]) * tw + abs(d[1]) * th))
            x0 = int(min(max(c[0] - tw / 2, 2), w - tw - 2))
            y0 = int(min(max(c[1] - th / 2, 2), h - th - 2))
            r = (x0, y0, x0 + tw, y0 + th)
            score = 1000 * sum(_overlap(r, b) for b in boxes.values()) + 20 * _inside(agents_px, r, 3) + i
            if best_score is None or score < best_score:
                best, best_score = r, score
        return best

    def _draw_headings(self, frame: np.ndarray, obs: Observation, project: Projector) -> None:
        cv2 = self.cv2
        pos = np.asarray(obs.positions, float)
        hd = np.asarray(obs.headings, float)
        tip = pos + 2.0 * self.heading_radius * hd
        if self.heading_height:
            z = np.full((len(pos), 1), self.heading_height)
            pos, tip = np.hstack([pos, z]), np.hstack([tip, z])
        p0, ok0 = project(pos)
        p1, ok1 = project(tip)
        v = p1 - p0
        length = np.linalg.norm(v, axis=1)
        scale = np.where(length < self.min_heading_px, self.min_heading_px / np.maximum(length, 1e-9), 1.0)
        p1 = p0 + v * scale[:, None]
        thick = int(np.clip(np.median(np.maximum(length, self.min_heading_px)) / 7, 1, 4))
        for a, b, ok in zip(np.round(p0).astype(int), np.round(p1).astype(int), ok0 & ok1):
            if ok:
                cv2.arrowedLine(frame, (int(a[0]), int(a[1])), (int(b[0]), int(b[1])), self.style.heading, thick,
                                cv2.LINE_AA, tipLength=0.45)

    def _draw_scale_bar(self, frame: np.ndarray, project: Projector) -> Rect | None:
        """A ground bar of the fixed length near the bottom-right corner (needs a projector with
        ``ground_point``, i.e. a 3D camera)."""
        ground = getattr(getattr(project, "__self__", None), "ground_point", None)
        if ground is None:
            return None
        cv2 = self.cv2
        h, w = frame.shape[:2]
        length, unit = self.scale_bar
        g = ground(w - 16, h - 16)
        if g is None:
            return None
        (a, b), ok = project(np.array([g - [length, 0.0], g]))
        if not ok.all() or not (0 <= a[0] < w and 0 <= b[0] <= w):
            return None
        a, b = np.round(a).astype(int), np.round(b).astype(int)
        col = self.style.scale
        cv2.line(frame, tuple(int(v) for v in a), tuple(int(v) for v in b), col, 2, cv2.LINE_AA)
        for q in (a, b):
            cv2.line(frame, (int(q[0]), int(q[1]) - 4), (int(q[0]), int(q[1]) + 4), col, 1, cv2.LINE_AA)
        label = f"{length:g} {unit}".strip()
        fs = max(0.4, h / 1100)
        (tw, th), _ = cv2.getTextSize(label, cv2.FONT_HERSHEY_SIMPLEX, fs, 1)
        x0, y0 = int(max(a[0], b[0])) - tw, int(min(a[1], b[1])) - 8
        cv2.putText(frame, label, (x0, y0), cv2.FONT_HERSHEY_SIMPLEX, fs, col, 1, cv2.LINE_AA)
        return (x0 - 2, y0 - th - 2, int(max(a[0], b[0], x0 + tw)) + 2, int(max(a[1], b[1])) + 6)

    def _legend_image(self, height: int) -> tuple[np.ndarray, np.ndarray]:
        """The legend drawn once: (image, alpha) of its panel."""
        cv2 = self.cv2
        st = self.style
        fs = max(0.4, height / 1150)
        font = cv2.FONT_HERSHEY_SIMPLEX
        items = [("arrow" if self.agent_mark == "arrow" else "triangle",
                  "robot heading" if self.agent_mark == "arrow" else "agent, pointing along its heading")]
        if self.ghosts:
            items.append(("ring", "PyBullet robot, same step"))
        if "trails" in self.show and self.trail_length:
            items.append(("trail", f"trail, last {self.trail_length} frames"))
        if "box" in self.show:
            items.append(("box", "motion-aligned box (elongation)"))
        if "target" in self.show:
            items.append(("target", "target" + (", arrival radius" if self.arrival_radius > 0 else "")))
        sizes = [cv2.getTextSize(t, font, fs, 1)[0] for _, t in items]
        lh = max(s[1] for s in sizes) + int(10 * fs + 5)
        icon = lh + 6
        pw = icon + max(s[0] for s in sizes) + 14
        ph = lh * len(items) + 8
        img = np.empty((ph, pw, 3), np.uint8)
        img[:] = st.panel
        for i, (kind, text) in enumerate(items):
            cy = 4 + lh * i + lh // 2
            x0, x1 = 6, 6 + icon - 6
            cx = (x0 + x1) // 2
            r = max(3, lh // 3)
            if kind == "triangle":
                pts = np.array([[cx + r + 2, cy], [cx - r, cy - r], [cx - r, cy + r]], np.int32)
                cv2.fillPoly(img, [pts], (230, 150, 80), cv2.LINE_AA)
            elif kind == "arrow":
                cv2.circle(img, (cx, cy), r, (120, 200, 120), -1, cv2.LINE_AA)
                cv2.arrowedLine(img, (cx - r, cy), (x1, cy), st.heading, 2, cv2.LINE_AA, tipLength=0.45)
            elif kind == "ring":
                cv2.circle(img, (cx, cy), r, st.ghost, 1, cv2.LINE_AA)
            elif kind == "trail":
                cv2.line(img, (x0, cy + r // 2), (x1, cy - r // 2), st.trail, 2, cv2.LINE_AA)
            elif kind == "box":
                cv2.rectangle(img, (x0, cy - r), (x1, cy + r), st.box, 1, cv2.LINE_AA)
            elif kind == "target":
                cv2.circle(img, (cx, cy), r + 1, st.target, 1, cv2.LINE_AA)
                cv2.drawMarker(img, (cx, cy), st.target, cv2.MARKER_CROSS, r + 2, 1, cv2.LINE_AA)
            cv2.putText(img, text, (x0 + icon, cy + sizes[i][1] // 2), font, fs, st.text, 1, cv2.LINE_AA)
        # the icons and text are opaque, the panel behind them translucent
        alpha = np.where((img != st.panel).any(axis=2), 1.0, st.panel_alpha).astype(np.float32)[..., None]
        return img, alpha

    def _draw_legend(self, frame: np.ndarray, agents_px: np.ndarray, project: Projector, target: np.ndarray,
                     boxes: dict[str, Rect]) -> Rect:
        h, w = frame.shape[:2]
        if self._legend is None:
            self._legend = self._legend_image(h)
        img, alpha = self._legend
        ph, pw = img.shape[:2]
        (tp,), _ = project(target[None, :])
        corners = {"bl": (6, h - ph - 6), "br": (w - pw - 6, h - ph - 6), "tr": (w - pw - 6, 6), "tl": (6, 6)}

        def rect_at(c):
            x0, y0 = corners[c]
            for b in boxes.values():  # slide up above a box in the way at the bottom (the scale bar)
                if c[0] == "b" and _overlap((x0, y0, x0 + pw, y0 + ph), b):
                    y0 = min(y0, b[1] - ph - 4)
            return (x0, max(y0, 0), x0 + pw, max(y0, 0) + ph)

        def score(c):
            r = rect_at(c)
            return (1000 * sum(_overlap(r, b) for b in boxes.values()) + 10 * _inside(agents_px, r, 4)
                    + 50 * _inside(tp[None, :], r, 20))

        cur = self._legend_corner
        best = min(corners, key=score)
        if cur is None or score(best) + 10 < score(cur):  # stay put unless clearly better
            self._legend_corner = cur = best
        x0, y0, x1, y1 = rect_at(cur)
        x1, y1 = min(x1, w), min(y1, h)
        roi = frame[y0:y1, x0:x1]
        a = alpha[: y1 - y0, : x1 - x0]
        roi[:] = (img[: y1 - y0, : x1 - x0] * a + roi * (1 - a)).astype(np.uint8)
        return (x0, y0, x1, y1)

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

    def _label(self, frame: np.ndarray, text: str, anchor: np.ndarray, prefer: np.ndarray, gap: float,
               agents_px: np.ndarray, boxes: dict[str, Rect]) -> Rect:
        cv2 = self.cv2
        h = frame.shape[0]
        fs = max(0.4, h / 1100)
        thick = max(1, h // 300)
        (tw, th), base = cv2.getTextSize(text, cv2.FONT_HERSHEY_SIMPLEX, fs, thick)
        r = self._place(frame, anchor, prefer, (tw + 6, th + base + 6), gap, agents_px, boxes)
        roi = frame[r[1]:r[3], r[0]:r[2]]
        roi[:] = (roi * 0.35 + 255 * 0.65).astype(np.uint8)  # a light backing keeps it readable
        cv2.putText(frame, text, (r[0] + 3, r[3] - base - 3), cv2.FONT_HERSHEY_SIMPLEX, fs, self.style.target,
                    thick, cv2.LINE_AA)
        return r

    def _draw_target(self, frame: np.ndarray, target: np.ndarray, project: Projector,
                     agents_px: np.ndarray | None = None, boxes: dict[str, Rect] | None = None) -> Rect | None:
        """The target and its label; returns the label's box."""
        cv2 = self.cv2
        h, w = frame.shape[:2]
        col = self.style.target
        thick = max(1, h // 300)
        agents_px = np.zeros((0, 2)) if agents_px is None else agents_px
        boxes = {} if boxes is None else boxes
        (tp,), (ok,) = project(target[None, :])
        on_screen = ok and 0 <= tp[0] < w and 0 <= tp[1] < h
        centroid = agents_px.mean(axis=0) if len(agents_px) else np.array([w / 2, h / 2])
        if on_screen:
            s = max(6, h // 60)
            gap = float(s)
            if self.arrival_radius > 0:
                ang = np.linspace(0, 2 * np.pi, 33)[:-1]
                ring = target + self.arrival_radius * np.column_stack([np.cos(ang), np.sin(ang)])
                rp, rok = project(ring)
                if rok.all():
                    cv2.polylines(frame, [np.round(rp).astype(np.int32)], True, col, thick, cv2.LINE_AA)
                    gap = max(gap, float(np.linalg.norm(rp - tp, axis=1).max()) + 3)
            c = tuple(int(round(v)) for v in tp)
            cv2.drawMarker(frame, c, col, cv2.MARKER_CROSS, 2 * s, thick + 1, cv2.LINE_AA)
            # the label on the side away from the group, outside the ring
            return self._label(frame, "target", tp, tp - centroid, gap, agents_px, boxes)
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
        return self._label(frame, "target", tail, -d, 4.0, agents_px, boxes)

    def text_panel(self, frame: np.ndarray, lines: list[str], corner: str = "tl") -> Rect:
        """A semi-transparent panel of text lines in a corner; returns its box."""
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
        return (x0, y0, x1, y1)
