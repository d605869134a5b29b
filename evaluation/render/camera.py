"""Camera controllers: where to look from, frame by frame, given the group's state.

Pure numpy (no PyBullet): a controller turns the observation into a :class:`CameraPose`, and a
pose gives OpenGL view and projection matrices (the ones ``pybullet.getCameraImage`` takes,
built here so that the overlays project world points with exactly the matrices the renderer
used) and projects world points to pixels.

Views (``VIEWS``):

- ``fixed`` (the default of ``pssim render`` and the demo): chosen once from the start: frames
  the whole run, i.e. the start disc and the group's footprint around the target
  (:func:`run_extent`), seen from the south (north up, east right), and never moves, so the
  scale stays the same through the video.
- ``follow``: oblique camera from the south (the same orientation) that follows the group's
  centroid and zooms to keep every agent in frame. Zooming out is fast (nobody leaves the frame
  for long), zooming in and panning are slow, so the picture does not jitter.
- ``topdown``: straight down over the group (north up), following and zooming like ``follow``.
- ``chase``: low behind the group along its smoothed mean heading, looking where it goes.

Smoothing time constants are in control steps, so they mean the same in the paper's units and
in metres and seconds.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from pssim.errors import PssimError

VIEWS = ("fixed", "follow", "topdown", "chase")
DEFAULT_VIEW = "fixed"


def run_extent(positions: np.ndarray, target: np.ndarray, min_radius: float = 0.0) -> tuple[np.ndarray, float]:
    """(centre, radius) of the ground region a whole run covers, from its first frame: the start
    positions, and the group's start footprint moved onto the target (where it arrives)."""
    pos = np.asarray(positions, float)
    c0 = pos.mean(axis=0)
    spread = max(float(np.sqrt(((pos - c0) ** 2).sum(axis=1).max())), min_radius * 0.5)
    t = np.asarray(target, float)
    pts = np.vstack([pos, t[None, :] + [[spread, 0], [-spread, 0], [0, spread], [0, -spread]]])
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    return (lo + hi) / 2, max(float(np.linalg.norm(hi - lo)) / 2, min_radius, 1e-9)


class ViewError(PssimError, ValueError):
    """Unknown camera view name."""


def check_view(name: str) -> str:
    if name not in VIEWS:
        raise ViewError(f"unknown view {name!r}; choose one of {', '.join(VIEWS)}")
    return name


def _unit(v: np.ndarray) -> np.ndarray:
    n = float(np.linalg.norm(v))
    return v / n if n > 0 else v


@dataclass(frozen=True)
class CameraPose:
    """A pinhole camera: eye and target points (3,), an up vector and a vertical field of view."""

    eye: np.ndarray
    target: np.ndarray
    up: np.ndarray
    fov_deg: float = 50.0
    near: float = 0.01
    far: float = 100.0

    def view_matrix(self) -> np.ndarray:
        """4x4 world-to-camera matrix (OpenGL lookAt, as ``pybullet.computeViewMatrix``)."""
        eye = np.asarray(self.eye, float)
        f = _unit(np.asarray(self.target, float) - eye)
        s = _unit(np.cross(f, np.asarray(self.up, float)))
        u = np.cross(s, f)
        m = np.eye(4)
        m[0, :3], m[1, :3], m[2, :3] = s, u, -f
        m[0, 3], m[1, 3], m[2, 3] = -s @ eye, -u @ eye, f @ eye
        return m

    def projection_matrix(self, aspect: float) -> np.ndarray:
        """4x4 perspective matrix (as ``pybullet.computeProjectionMatrixFOV``)."""
        f = 1.0 / math.tan(math.radians(self.fov_deg) / 2)
        n, fa = self.near, self.far
        m = np.zeros((4, 4))
        m[0, 0], m[1, 1] = f / aspect, f
        m[2, 2], m[2, 3] = (fa + n) / (n - fa), 2 * fa * n / (n - fa)
        m[3, 2] = -1.0
        return m

    def project(self, points: np.ndarray, width: int, height: int) -> tuple[np.ndarray, np.ndarray]:
        """Pixel coordinates (n, 2) of world points (n, 3) or ground points (n, 2), and a mask
        of the points in front of the camera."""
        p = np.asarray(points, float)
        if p.shape[-1] == 2:
            p = np.concatenate([p, np.zeros(p.shape[:-1] + (1,))], axis=-1)
        flat = p.reshape(-1, 3)
        clip = np.c_[flat, np.ones(len(flat))] @ (self.projection_matrix(width / height) @ self.view_matrix()).T
        w = clip[:, 3]
        front = w > 1e-9
        ws = np.where(front, w, 1.0)
        px = np.column_stack([(clip[:, 0] / ws + 1) * 0.5 * width, (1 - clip[:, 1] / ws) * 0.5 * height])
        return px.reshape(p.shape[:-1] + (2,)), front.reshape(p.shape[:-1])

    def ground_point(self, px: float, py: float, width: int, height: int) -> np.ndarray | None:
        """The ground point (z = 0) seen at pixel (px, py), or None when that ray misses the ground."""
        m = np.linalg.inv(self.projection_matrix(width / height) @ self.view_matrix())
        ndc = np.array([2 * px / width - 1, 1 - 2 * py / height])
        a = m @ np.r_[ndc, -1.0, 1.0]
        b = m @ np.r_[ndc, 1.0, 1.0]
        a, b = a[:3] / a[3], b[:3] / b[3]
        dz = b[2] - a[2]
        if abs(dz) < 1e-12:
            return None
        s = -a[2] / dz
        if s < 0:
            return None
        return (a + s * (b - a))[:2]

    def pybullet_matrices(self, width: int, height: int) -> tuple[list[float], list[float]]:
        """(viewMatrix, projectionMatrix) as the flat column-major lists PyBullet takes."""
        return (self.view_matrix().T.ravel().tolist(),
                self.projection_matrix(width / height).T.ravel().tolist())


@dataclass(frozen=True)
class OrthoPose:
    """A camera straight down with an orthographic projection: a true map of the ground.

    ``center`` (2,) is the ground point drawn at pixel (width / 2, height / 2), ``scale`` the
    pixels per world unit (the same everywhere in the frame, whatever the height of a point),
    ``up`` (2,) the ground direction drawn upwards (north, +y, by default); ``eye_height`` is
    where the camera sits above the ground (it only bounds the depth range: anything between
    the ground and ``eye_height * (1 - 1e-3)`` is drawn).

    Pixel coordinates are OpenCV's (pixel i is centred on x = i, as the 2D renderer's
    :meth:`~evaluation.render.topdown.TopDownRenderer.project` and OpenCV drawing use them);
    the projection is shifted by half a pixel so that the rasteriser, whose pixel i covers
    [i, i + 1), puts a ground point on exactly the pixel :meth:`project` names.
    """

    center: np.ndarray
    scale: float
    up: np.ndarray = field(default_factory=lambda: np.array([0.0, 1.0]))
    eye_height: float = 10.0

    @property
    def near(self) -> float:
        return self.eye_height * 1e-3

    @property
    def far(self) -> float:
        return self.eye_height * 2.0

    def view_matrix(self) -> np.ndarray:
        """4x4 world-to-camera matrix: eye above ``center`` looking down, ``up`` up the screen."""
        c = np.asarray(self.center, float)
        up = np.r_[_unit(np.asarray(self.up, float)), 0.0]
        eye = np.r_[c, self.eye_height]
        return CameraPose(eye, np.r_[c, 0.0], up).view_matrix()

    def projection_matrix(self, width: int, height: int) -> np.ndarray:
        """4x4 orthographic matrix (``glOrtho``) of a ``width`` x ``height`` frame at ``scale``."""
        s = float(self.scale)
        left = -(width / 2 + 0.5) / s
        right = left + width / s
        top = (height / 2 + 0.5) / s
        bottom = top - height / s
        n, f = self.near, self.far
        m = np.zeros((4, 4))
        m[0, 0], m[0, 3] = 2 / (right - left), -(right + left) / (right - left)
        m[1, 1], m[1, 3] = 2 / (top - bottom), -(top + bottom) / (top - bottom)
        m[2, 2], m[2, 3] = -2 / (f - n), -(f + n) / (f - n)
        m[3, 3] = 1.0
        return m

    def project(self, points: np.ndarray, width: int, height: int) -> tuple[np.ndarray, np.ndarray]:
        """Pixel coordinates (n, 2) of world points (n, 3) or ground points (n, 2) through the
        matrices PyBullet renders with, and a mask (all True: nothing is behind the camera)."""
        p = np.asarray(points, float)
        if p.shape[-1] == 2:
            p = np.concatenate([p, np.zeros(p.shape[:-1] + (1,))], axis=-1)
        flat = p.reshape(-1, 3)
        clip = np.c_[flat, np.ones(len(flat))] @ (self.projection_matrix(width, height) @ self.view_matrix()).T
        px = np.column_stack([(clip[:, 0] + 1) * 0.5 * width - 0.5, (1 - clip[:, 1]) * 0.5 * height - 0.5])
        return px.reshape(p.shape[:-1] + (2,)), np.ones(p.shape[:-1], dtype=bool)

    def ground_point(self, px: float, py: float, width: int, height: int) -> np.ndarray:
        """The ground point (z = 0) drawn at pixel (px, py)."""
        m = np.linalg.inv(self.projection_matrix(width, height) @ self.view_matrix())
        ndc = np.array([2 * (px + 0.5) / width - 1, 1 - 2 * (py + 0.5) / height])
        a = m @ np.r_[ndc, -1.0, 1.0]
        b = m @ np.r_[ndc, 1.0, 1.0]
        a, b = a[:3] / a[3], b[:3] / b[3]
        s = -a[2] / (b[2] - a[2])
        return (a + s * (b - a))[:2]

    def pybullet_matrices(self, width: int, height: int) -> tuple[list[float], list[float]]:
        """(viewMatrix, projectionMatrix) as the flat column-major lists PyBullet takes."""
        return (self.view_matrix().T.ravel().tolist(), self.projection_matrix(width, height).T.ravel().tolist())


class MapCamera:
    """An orthographic top-down camera that shows the ground exactly as a 2D map does.

    ``source`` is any object with ``center`` (2,), ``scale`` (pixels per world unit) and ``up``
    (2,) attributes, read at every frame: a :class:`~evaluation.render.topdown.TopDownRenderer`
    whose view was updated for this frame (the point-agent twin of a side-by-side video), so
    that both panels map every world point to the same pixel, in every view (``fixed``,
    ``follow``, ``topdown``, ``chase``). ``eye_height`` must clear the tallest body.
    """

    name = "map"

    def __init__(self, source, *, eye_height: float = 10.0):
        self.source = source
        self.eye_height = float(eye_height)

    def pose(self, t, positions, headings, target) -> OrthoPose:
        src = self.source
        return OrthoPose(np.array(src.center, float), float(src.scale), np.array(src.up, float), self.eye_height)


class GroupTracker:
    """Smoothed centroid, radius and mean heading of the group.

    Args:
        tau_pan: time constant of the centroid, control steps.
        tau_zoom_out, tau_zoom_in: time constants of the radius growing / shrinking.
        tau_turn: time constant of the heading (chase view).
        min_radius: smallest radius framed (world units), so two agents do not fill the screen.
    """

    def __init__(self, tau_pan: float = 8.0, tau_zoom_out: float = 1.5, tau_zoom_in: float = 25.0,
                 tau_turn: float = 15.0, min_radius: float = 0.0):
        self.tau_pan, self.tau_zoom_out, self.tau_zoom_in, self.tau_turn = tau_pan, tau_zoom_out, tau_zoom_in, tau_turn
        self.min_radius = min_radius
        self.center: np.ndarray | None = None
        self.radius = 0.0
        self.heading = np.array([1.0, 0.0])
        self._t: int | None = None

    @staticmethod
    def _alpha(steps: float, tau: float) -> float:
        return 1.0 if tau <= 0 else 1.0 - math.exp(-max(steps, 0.0) / tau)

    def update(self, t: int, positions: np.ndarray, headings: np.ndarray) -> None:
        c = positions.mean(axis=0)
        r = max(float(np.sqrt(((positions - c) ** 2).sum(axis=1).max())), self.min_radius)
        h = _unit(headings.mean(axis=0))
        if not np.any(h):
            h = self.heading
        if self.center is None:
            self.center, self.radius, self.heading, self._t = c, r, h, t
            return
        dt = t - self._t
        self._t = t
        self.center = self.center + self._alpha(dt, self.tau_pan) * (c - self.center)
        # the group must stay in frame even while the centre lags: frame it from the smoothed
        # centre, and zoom out fast, in slowly
        r_needed = max(float(np.sqrt(((positions - self.center) ** 2).sum(axis=1).max())), self.min_radius)
        tau = self.tau_zoom_out if r_needed > self.radius else self.tau_zoom_in
        self.radius += self._alpha(dt, tau) * (r_needed - self.radius)
        new_h = _unit(self.heading + self._alpha(dt, self.tau_turn) * (h - self.heading))
        if np.any(new_h):
            self.heading = new_h


class CameraController:
    """Base: ``pose(t, positions, headings, target)`` -> :class:`CameraPose` (or a 2D view)."""

    name = "base"

    def __init__(self, *, fov_deg: float = 50.0, margin: float = 1.25, min_radius: float = 0.0,
                 look_height: float = 0.0, aspect: float = 4 / 3, tracker: GroupTracker | None = None):
        self.fov_deg = fov_deg
        self.margin = margin
        self.look_height = look_height  # height of the agents' centres (look at them, not the floor)
        self.aspect = aspect
        self.tracker = tracker or GroupTracker(min_radius=min_radius)

    def _fit_distance(self, radius: float) -> float:
        half = math.radians(self.fov_deg) / 2
        half = min(half, math.atan(math.tan(half) * self.aspect))  # the narrower side
        return self.margin * radius / math.sin(half)

    def _clip(self, eye, target, up) -> CameraPose:
        dist = float(np.linalg.norm(np.asarray(eye) - np.asarray(target)))
        return CameraPose(np.asarray(eye, float), np.asarray(target, float), np.asarray(up, float), self.fov_deg,
                          near=max(dist * 1e-3, 1e-4), far=dist * 20 + 10)

    def pose(self, t: int, positions: np.ndarray, headings: np.ndarray, target: np.ndarray) -> CameraPose:
        raise NotImplementedError


class FollowCamera(CameraController):
    """Oblique view from a fixed compass bearing that follows and frames the group."""

    name = "follow"

    def __init__(self, *, azimuth_deg: float = -90.0, pitch_deg: float = 55.0, **kw):
        super().__init__(**kw)
        self.azimuth = math.radians(azimuth_deg)  # direction from the group to the camera
        self.pitch = math.radians(pitch_deg)

    def pose(self, t, positions, headings, target):
        self.tracker.update(t, positions, headings)
        c = np.r_[self.tracker.center, self.look_height]
        d = self._fit_distance(self.tracker.radius)
        off = d * np.array([math.cos(self.pitch) * math.cos(self.azimuth),
                            math.cos(self.pitch) * math.sin(self.azimuth), math.sin(self.pitch)])
        return self._clip(c + off, c, [0.0, 0.0, 1.0])


class TopDownCamera(CameraController):
    """Straight down over the group, north (+y) up."""

    name = "topdown"

    def pose(self, t, positions, headings, target):
        self.tracker.update(t, positions, headings)
        c = np.r_[self.tracker.center, self.look_height]
        d = self._fit_distance(self.tracker.radius)
        return self._clip(c + [0.0, 0.0, d], c, [0.0, 1.0, 0.0])


class ChaseCamera(CameraController):
    """Low behind the group along its smoothed heading, looking ahead of it."""

    name = "chase"

    def __init__(self, *, pitch_deg: float = 28.0, **kw):
        super().__init__(**kw)
        self.pitch = math.radians(pitch_deg)

    def pose(self, t, positions, headings, target):
        self.tracker.update(t, positions, headings)
        h = self.tracker.heading
        r = self.tracker.radius
        c = np.r_[self.tracker.center + 0.3 * r * h, self.look_height]
        d = self._fit_distance(r) * 1.1
        off = d * np.r_[-math.cos(self.pitch) * h, math.sin(self.pitch)]
        return self._clip(c + off, c, [0.0, 0.0, 1.0])


class FixedCamera(CameraController):
    """Chosen at the first frame to show the start region and the target; never moves."""

    name = "fixed"

    def __init__(self, *, azimuth_deg: float = -90.0, pitch_deg: float = 65.0, **kw):
        super().__init__(**kw)
        self.azimuth = math.radians(azimuth_deg)
        self.pitch = math.radians(pitch_deg)
        self._pose: CameraPose | None = None

    def pose(self, t, positions, headings, target):
        if self._pose is None:
            centre, r = run_extent(positions, target, self.tracker.min_radius)
            c = np.r_[centre, self.look_height]
            # the margin is on the radius of the region's circle: its square box has room to spare
            d = self._fit_distance(r * 0.62)
            off = d * np.array([math.cos(self.pitch) * math.cos(self.azimuth),
                                math.cos(self.pitch) * math.sin(self.azimuth), math.sin(self.pitch)])
            self._pose = self._clip(c + off, c, [0.0, 0.0, 1.0])
        return self._pose


def make_camera(view: str, **kw) -> CameraController:
    """A controller for a view name of :data:`VIEWS`."""
    cls = {"follow": FollowCamera, "fixed": FixedCamera, "topdown": TopDownCamera, "chase": ChaseCamera}
    return cls[check_view(view)](**kw)
