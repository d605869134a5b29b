"""Off-screen frames of a PyBullet scene: eglRenderer plugin when it loads, else TinyRenderer.

The eglRenderer plugin (shipped inside the pybullet wheel) loads on a machine without a GPU
through Mesa's software rasteriser and on a GPU machine through the vendor driver; it is
3-4x faster than TinyRenderer at 640x480 (``docs/physics.md``). The choice is made
once per physics client, logged, and kept in :attr:`PyBulletRenderer.backend` with the reason
in :attr:`PyBulletRenderer.backend_reason`, so callers can report it.

The renderer only reads the scene (``getCameraImage``); it never steps or changes the world.
"""

from __future__ import annotations

import contextlib
import importlib.util
import logging
import os
import tempfile
import time
from pathlib import Path

import numpy as np

from pssim.errors import PssimError
from pssim.world import Observation

from ._deps import quiet_fds, require_cv2, require_pybullet
from .camera import DEFAULT_VIEW, CameraController, CameraPose, OrthoPose, make_camera
from .overlay import Overlay

log = logging.getLogger(__name__)

BACKENDS = ("auto", "egl", "tiny")

#: Set to a path to try another EGL plugin library (or a bogus one to force the fallback).
EGL_PLUGIN_ENV = "PSSIM_EGL_PLUGIN"


class RendererError(PssimError, ValueError):
    """A renderer option is invalid, or the required backend is unavailable."""


def egl_plugin_path() -> str | None:
    """Path of the eglRenderer plugin library, or None when pybullet ships none."""
    env = os.environ.get(EGL_PLUGIN_ENV)
    if env:
        return env
    spec = importlib.util.find_spec("eglRenderer")
    return spec.origin if spec is not None else None


def load_egl_plugin(client: int) -> tuple[int, str]:
    """Try to load the eglRenderer plugin into ``client``.

    Returns:
        (plugin id, reason): id >= 0 on success, -1 with the reason why not.
    """
    p = require_pybullet()
    path = egl_plugin_path()
    if path is None:
        return -1, "pybullet ships no eglRenderer plugin"
    if not os.path.exists(path):
        return -1, f"eglRenderer plugin {path} not found"
    try:
        with quiet_fds(1, 2):  # the plugin prints GL vendor strings on stdout
            pid = p.loadPlugin(path, "_eglRendererPlugin", physicsClientId=client)
    except p.error as exc:  # pragma: no cover - pybullet raises only for a dead client
        return -1, f"eglRenderer plugin failed: {exc}"
    if pid < 0:
        return -1, "eglRenderer plugin did not load (no EGL display, even software)"
    return pid, "eglRenderer plugin loaded"


def _write_ground(folder: Path, tile: float, tiles: int) -> tuple[str, str]:
    """A square OBJ ground of ``tiles`` x ``tiles`` checker squares of side ``tile`` and its texture."""
    cv2 = require_cv2()
    half = tile * tiles / 2
    rep = tiles / 2  # the texture holds 2 x 2 squares
    obj = folder / "ground.obj"
    obj.write_text(
        "# pssim render ground\n"
        f"v {half} {-half} 0\nv {half} {half} 0\nv {-half} {half} 0\nv {-half} {-half} 0\n"
        f"vt {rep} 0\nvt {rep} {rep}\nvt 0 {rep}\nvt 0 0\nvn 0 0 1\n"
        "f 1/1/1 2/2/1 3/3/1\nf 1/1/1 3/3/1 4/4/1\n", encoding="ascii")
    tex = np.empty((64, 64, 3), np.uint8)
    tex[:] = (226, 226, 222)
    tex[:32, :32] = tex[32:, 32:] = (200, 204, 204)
    png = folder / "ground.png"
    cv2.imwrite(str(png), tex)
    return str(obj), str(png)


class MirrorScene:
    """A second, render-only PyBullet client that copies the visual shapes of a world's client.

    Why a copy: the eglRenderer plugin only draws bodies created after it was loaded (bodies
    loaded before stay invisible; pybullet 3.2.7, measured), and the world builds its bodies in
    ``reset()`` before any recorder sees it. The mirror loads the plugin first, then recreates
    every visual shape (primitives and meshes, with their colours; textures are not carried
    over) as a static body, plus a checker ground whose squares are scaled to the scenario; each
    frame it copies the link poses (one ``getLinkStates`` per body, ~1-2 us per shape). The
    world's own client is only read, never changed.
    """

    def __init__(self, source: int, *, use_egl: bool, tile: float):
        self.p = require_pybullet()
        self.source = source
        self.client = self.p.connect(self.p.DIRECT)
        self.plugin, self.reason = (-1, "TinyRenderer requested")
        if use_egl:
            self.plugin, self.reason = load_egl_plugin(self.client)
        self._dir = tempfile.TemporaryDirectory(prefix="pssim-render-")
        self.tile = tile
        self._bodies: tuple[int, ...] = ()
        self._build()

    def _source_bodies(self) -> tuple[int, ...]:
        p, s = self.p, self.source
        return tuple(p.getBodyUniqueId(i, physicsClientId=s) for i in range(p.getNumBodies(physicsClientId=s)))

    def _build(self) -> None:
        p, c, s = self.p, self.client, self.source
        p.resetSimulation(physicsClientId=c)
        obj, png = _write_ground(Path(self._dir.name), self.tile, 400)
        gv = p.createVisualShape(p.GEOM_MESH, fileName=obj, physicsClientId=c)
        ground = p.createMultiBody(0, -1, gv, [0, 0, 0], physicsClientId=c)
        tex = p.loadTexture(png, physicsClientId=c)
        p.changeVisualShape(ground, -1, textureUniqueId=tex, rgbaColor=[1, 1, 1, 1], physicsClientId=c)
        self._bodies = self._source_bodies()
        self._links: list[tuple[int, list[int], list[tuple[int, tuple, tuple, int]]]] = []
        for b in self._bodies:
            shapes = []
            for e in p.getVisualShapeData(b, physicsClientId=s):
                link, geom, dims, fname, lpos, lorn, rgba = e[1], e[2], e[3], e[4], e[5], e[6], e[7]
                if geom == p.GEOM_SPHERE:
                    kw = {"radius": dims[0]}
                elif geom == p.GEOM_BOX:
                    kw = {"halfExtents": [d / 2 for d in dims]}
                elif geom in (p.GEOM_CYLINDER, p.GEOM_CAPSULE):
                    kw = {"radius": dims[1], "length": dims[0]}
                elif geom == p.GEOM_MESH and fname:
                    kw = {"fileName": fname.decode(), "meshScale": list(dims)}
                else:  # planes (the world's ground) and anything unknown: not drawn
                    continue
                try:
                    vis = p.createVisualShape(geom, rgbaColor=list(rgba), physicsClientId=c, **kw)
                except p.error:
                    log.warning("cannot draw a visual shape of body %d link %d", b, link)
                    continue
                dst = p.createMultiBody(0, -1, vis, [0, 0, -100], physicsClientId=c)
                shapes.append((link, tuple(lpos), tuple(lorn), dst))
            if shapes:
                links = sorted({sh[0] for sh in shapes if sh[0] >= 0})
                info = p.getDynamicsInfo(b, -1, physicsClientId=s)
                inv = p.invertTransform(info[3], info[4])
                self._links.append((b, links, shapes, inv))
        self.n_shapes = sum(len(x[2]) for x in self._links)

    def sync(self) -> None:
        """Copy the source's link poses (rebuilding if bodies were added or removed)."""
        p, c, s = self.p, self.client, self.source
        if self._source_bodies() != self._bodies:
            self._build()
        for b, links, shapes, inv in self._links:
            pos, orn = p.getBasePositionAndOrientation(b, physicsClientId=s)  # centre of mass
            frames = {-1: p.multiplyTransforms(pos, orn, inv[0], inv[1])}
            if links:
                for li, st in zip(links, p.getLinkStates(b, links, physicsClientId=s)):
                    frames[li] = (st[4], st[5])  # the URDF link frame
            for link, lpos, lorn, dst in shapes:
                fp, fo = frames[link]
                wp, wo = p.multiplyTransforms(fp, fo, lpos, lorn)
                p.resetBasePositionAndOrientation(dst, wp, wo, physicsClientId=c)

    def close(self) -> None:
        if self.client >= 0 and self.p.isConnected(physicsClientId=self.client):
            with quiet_fds(1, 2):  # "Destroy EGL OpenGL window."
                self.p.disconnect(physicsClientId=self.client)
        self.client = -1
        self._dir.cleanup()


class PyBulletRenderer:
    """Renders a PyBullet world's scene through a camera controller, with overlays.

    Args:
        client: the world's PyBullet client id (``PyBulletWorld.client``); only read.
        width, height: frame size, pixels.
        camera: a :class:`CameraController`, or a view name for :func:`make_camera`.
        backend: ``auto`` (EGL plugin if it loads, else TinyRenderer), ``egl`` (error if the
            plugin cannot load) or ``tiny``.
        overlay: overlay drawn on every frame (None for none).
        ground_tile: side of the ground's checker squares, metres.
        camera_kw: passed to :func:`make_camera` when ``camera`` is a name.
        share: another renderer of the same world whose mirror scene (and backend) this one
            reuses, so that one world can be filmed through two cameras (the perspective video
            and the map-like panel of the side-by-side) without a second EGL context; the
            renderer that built the mirror closes it.

    Attributes:
        backend: "egl" or "tiny", as chosen; backend_reason: why.
    """

    def __init__(self, client: int, width: int, height: int, *, camera: CameraController | str = DEFAULT_VIEW,
                 backend: str = "auto", overlay: Overlay | None = None, ground_tile: float = 0.1,
                 share: "PyBulletRenderer | None" = None, **camera_kw):
        if backend not in BACKENDS:
            raise RendererError(f"unknown renderer {backend!r}; choose one of {', '.join(BACKENDS)}")
        self.p = require_pybullet()
        self.cv2 = require_cv2()
        self.width, self.height = int(width), int(height)
        camera_kw.setdefault("aspect", self.width / self.height)
        self.camera = make_camera(camera, **camera_kw) if isinstance(camera, str) else camera
        self.overlay = overlay
        self._owns_mirror = share is None
        if share is not None:
            if share.mirror.source != client:
                raise RendererError("a shared renderer must film the same PyBullet client")
            self.mirror = share.mirror
            self.backend, self.backend_reason = share.backend, share.backend_reason
        else:
            self.mirror = MirrorScene(client, use_egl=backend != "tiny", tile=ground_tile)
            if self.mirror.plugin >= 0:
                self.backend, self.backend_reason = "egl", self.mirror.reason
            elif backend == "egl":
                reason = self.mirror.reason
                self.mirror.close()
                raise RendererError(f"renderer egl requested but unavailable: {reason}")
            elif backend == "tiny":
                self.backend, self.backend_reason = "tiny", "TinyRenderer requested"
            else:
                self.backend, self.backend_reason = "tiny", f"TinyRenderer fallback: {self.mirror.reason}"
            log.info("PyBullet rendering with %s (%s)", self.backend, self.backend_reason)
        self._renderer_flag = self.p.ER_BULLET_HARDWARE_OPENGL if self.backend == "egl" else self.p.ER_TINY_RENDERER
        self.pose: CameraPose | OrthoPose | None = None
        self.sync_seconds = 0.0

    def project(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """World ground points to pixels with the pose of the last frame."""
        return self.pose.project(points, self.width, self.height)

    def ground_point(self, px: float, py: float) -> np.ndarray | None:
        """The ground point seen at a pixel of the last frame (the overlay's scale bar)."""
        return self.pose.ground_point(px, py, self.width, self.height)

    def grab(self, pose: CameraPose | OrthoPose) -> np.ndarray:
        """The scene through ``pose`` (perspective or orthographic) as a (height, width, 3) BGR
        frame, no overlays."""
        t0 = time.perf_counter()
        self.mirror.sync()
        self.sync_seconds += time.perf_counter() - t0
        self.pose = pose
        view, proj = pose.pybullet_matrices(self.width, self.height)
        with quiet_fds(1) if self.backend == "egl" else contextlib.nullcontext():
            # the plugin prints "ven = ..." on stdout at its first frames
            _, _, rgba, _, _ = self.p.getCameraImage(
                self.width, self.height, viewMatrix=view, projectionMatrix=proj, renderer=self._renderer_flag,
                flags=self.p.ER_NO_SEGMENTATION_MASK, physicsClientId=self.mirror.client)
        rgba = np.asarray(rgba, dtype=np.uint8).reshape(self.height, self.width, 4)
        return self.cv2.cvtColor(rgba, self.cv2.COLOR_RGBA2BGR)

    def render(self, obs: Observation, extra_lines: tuple[str, ...] = ()) -> np.ndarray:
        """Move the camera for this observation, grab the frame and draw the overlays."""
        pose = self.camera.pose(obs.t, obs.positions, obs.headings, obs.target)
        frame = self.grab(pose)
        if self.overlay is not None:
            self.overlay.draw(frame, obs, self.project, extra_lines)
        return frame

    def close(self) -> None:
        """Disconnect the mirror client (the world's client is left alone); a renderer that
        shares another's mirror leaves it to that one."""
        if self._owns_mirror:
            self.mirror.close()
