"""The jobs behind ``pssim render`` and the demo: a rollout with video recorders around it.

:func:`render_run` checks every option and output path first (before any world is built or a
frame rendered), opens the video writers (temporary files), runs the rollout(s) with the
recorders as observers and only then renames the videos into place. With ``side_by_side`` it
first runs the point-agent twin (same scenario, same seed) and keeps its states every k steps,
then runs the PyBullet world and writes, per frame, the twin's panel at the same control step
next to a PyBullet panel filmed straight down through an orthographic camera that reads the
twin panel's view (:class:`~evaluation.render.camera.MapCamera`): both panels are maps at one
scale, centre and orientation, so a world point lands on the same pixel in both (by default the
``fixed`` view: the whole run, north up, one scale for the video), with the same grid (the
ground's checker square) and the same scale bar. The PyBullet video itself keeps its
perspective camera (``opts.view``); when both are written the scene is filmed twice per frame.
The result's ``codec`` is the codec actually written (``h264``, or ``mp4v`` when PyAV is
missing, with ``codec_note`` saying why).
"""

from __future__ import annotations

import contextlib
import logging
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from pssim.config import ScenarioConfig
from pssim.errors import PssimError
from pssim.kinematic import KinematicWorld
from pssim.policy import Policy
from pssim.rollout import rollout

from ._deps import quiet_fds, require_cv2
from .camera import DEFAULT_VIEW, MapCamera, check_view
from .overlay import Overlay
from .pybullet_camera import BACKENDS, PyBulletRenderer, RendererError
from .recorder import RenderRecorder, SideBySideRenderer, StateRecorder, VideoSink
from .topdown import TopDownRenderer
from .video import VideoError, VideoWriter, check_output_path, check_size, resolve_codec

log = logging.getLogger(__name__)

WORLDS = ("kinematic", "pybullet")


@dataclass(frozen=True)
class RenderOptions:
    """Video options shared by ``pssim render`` and ``pssim demo``.

    Attributes:
        width, height: frame size of one view, pixels (a side-by-side video is twice as wide).
        fps: frames per second of the files.
        every: render every k-th control step.
        view: camera view (``fixed``: the whole run, the default; ``follow``, ``topdown``, ``chase``).
        codec: a codec name of :data:`~evaluation.render.video.CODECS`, or None (by extension:
            H.264 for .mp4, mp4v when PyAV is missing).
        backend: PyBullet renderer: ``auto``, ``egl`` or ``tiny``.
        trail: trail length in frames (0 = none).
        overwrite: replace existing files (``--force``).
    """

    width: int = 640
    height: int = 480
    fps: float = 30.0
    every: int = 1
    view: str = DEFAULT_VIEW
    codec: str | None = None
    backend: str = "auto"
    trail: int = 30
    overwrite: bool = False

    def __post_init__(self) -> None:
        check_size(self.width, self.height)
        check_view(self.view)
        if self.backend not in BACKENDS:
            raise RendererError(f"unknown renderer {self.backend!r}; choose one of {', '.join(BACKENDS)}")
        if not isinstance(self.every, int) or self.every < 1:
            raise VideoError(f"--every must be a positive integer, got {self.every!r}")
        if self.trail < 0:
            raise VideoError(f"--trail must be >= 0, got {self.trail}")
        if not (0 < self.fps <= 240):
            raise VideoError(f"frame rate must be in (0, 240], got {self.fps!r}")


def _check_paths(opts: RenderOptions, *paths: Path | None) -> None:
    seen = set()
    for p in paths:
        if p is None:
            continue
        resolve_codec(p, opts.codec)
        check_output_path(p, overwrite=opts.overwrite)
        key = Path(p).resolve()
        if key in seen:
            raise VideoError(f"two videos would be written to the same file {p}")
        seen.add(key)


def _progress(total: int, desc: str, enabled: bool):
    if not enabled:
        return contextlib.nullcontext(None)
    from pssim.runner import progress_bar  # noqa: PLC0415 - tqdm, imported where used

    # timed from the first step: the first carries numba's compilation on a cold cache
    return progress_bar(total, desc, "step", file=sys.stderr, leave=False)


def _twin_overlay(scenario: ScenarioConfig, opts: RenderOptions, steps: int, label: str, unit: str,
                  ghosts: bool = False) -> Overlay:
    return Overlay(trail_length=opts.trail, arrival_radius=scenario.arrival_radius, dt=scenario.dt, time_unit=unit,
                   label=label, steps=steps, ghosts=ghosts)


def topdown_renderer(scenario: ScenarioConfig, opts: RenderOptions, steps: int, *, label: str,
                     agent_radius: float = 0.0, unit: str = "", view: str | None = None,
                     grid_step: float | None = None, scale_length: float | None = None,
                     ghosts: bool = False) -> TopDownRenderer:
    """The 2D renderer with the standard overlay for a scenario."""
    return TopDownRenderer(opts.width, opts.height, view=view or opts.view, agent_radius=agent_radius,
                           min_radius=scenario.R0 * 0.5, length_unit=unit, grid_step=grid_step,
                           scale_length=scale_length,
                           overlay=_twin_overlay(scenario, opts, steps, label, "s" if unit == "m" else "", ghosts))


def _codec_info(writers) -> dict[str, str]:
    """The codec actually written, and why H.264 was not, if it was not."""
    w = next(iter(writers))
    info = {"codec": w.codec_name}
    if w.fallback_reason:
        info["codec_note"] = f"mp4v instead of H.264: {w.fallback_reason} (pip install av)"
    return info


def render_kinematic(policy: Policy, scenario: ScenarioConfig, out: str | Path, *, steps: int | None = None,
                     seed: int = 0, opts: RenderOptions = RenderOptions(), progress: bool = False,
                     length_unit: str = "") -> dict[str, Any]:
    """Video of the point-agent world, drawn by the top-down 2D renderer."""
    out = Path(out)
    _check_paths(opts, out)
    steps = scenario.steps if steps is None else int(steps)
    require_cv2()
    world = KinematicWorld(scenario)
    t0 = time.perf_counter()
    renderer = topdown_renderer(scenario, opts, steps, label=f"point agents  N = {scenario.N}", unit=length_unit)
    with VideoWriter(out, (opts.width, opts.height), opts.fps, opts.codec, overwrite=opts.overwrite) as writer:
        rec = RenderRecorder(lambda w, o: renderer, [VideoSink(writer)], every=opts.every)
        with _progress(steps, "render kinematic", progress) as bar:
            res = rollout(world, policy, steps, seed, observers=[rec], progress=bar.update if bar else None)
    wall = time.perf_counter() - t0
    return {
        "world": "kinematic", "video": str(out), "frames": writer.frames, "size": [opts.width, opts.height],
        "fps": opts.fps, **_codec_info([writer]), "renderer": "opencv-2d", "view": opts.view,
        "every": opts.every, "steps": steps, "seed": seed, "N": scenario.N,
        "render_seconds": round(rec.render_seconds, 3), "write_seconds": round(writer.write_seconds, 3),
        "encode_seconds": round(writer.encode_seconds, 3),
        "write_share": round(writer.write_seconds / max(rec.render_seconds, 1e-9), 4),
        "wall_seconds": round(wall, 2), "summary": res.summary(),
    }


def render_pybullet(policy: Policy, scenario: ScenarioConfig, out: str | Path | None, *, robot: str = "epuck",
                    steps: int | None = None, seed: int = 0, opts: RenderOptions = RenderOptions(),
                    side_by_side: str | Path | None = None, progress: bool = False,
                    physics: Any = None, safety: Any = None) -> dict[str, Any]:
    """Video of the PyBullet world (and optionally the side-by-side video with its twin).

    ``safety``: a :class:`pssim.config.safety.SafetyConfig`; enabled, both worlds run the
    avoidance layer (docs/physics.md, section 19) with the robot's sensor geometry, as
    ``pssim validate`` does.

    Returns a summary: paths, frames, renderer chosen and why, timings, both runs' metrics and
    ``safety`` (the layer's one line).
    """

    out = None if out is None else Path(out)
    sbs = None if side_by_side is None else Path(side_by_side)
    if out is None and sbs is None:
        raise VideoError("nothing to write: give an output video or a side-by-side video")
    _check_paths(opts, out, sbs)
    steps = scenario.steps if steps is None else int(steps)
    require_cv2()
    t0 = time.perf_counter()
    world, make_twin, line = _worlds(scenario, robot, physics, safety)
    radius = world.spec.footprint_radius
    robot_name = world.spec.name
    info: dict[str, Any] = {"world": "pybullet", "robot": robot_name, "N": scenario.N, "steps": steps,
                            "seed": seed, "size": [opts.width, opts.height], "fps": opts.fps, "view": opts.view,
                            "every": opts.every, "safety": line}
    try:
        twin = None
        if sbs is not None:
            twin = StateRecorder(every=opts.every)
            with _progress(steps, "point-agent twin", progress) as bar:
                twin_res = rollout(make_twin(), policy, steps, seed, observers=[twin],
                                   progress=bar.update if bar else None)
            info["twin_summary"] = twin_res.summary()
        with contextlib.ExitStack() as stack:
            writers, recorders = _pybullet_recorders(stack, scenario, opts, steps, out, sbs, twin, radius,
                                                     robot_name, info)
            rec = recorders[0]
            with _progress(steps, f"PyBullet {scenario.N} x {robot_name}", progress) as bar:
                res = rollout(world, policy, steps, seed, observers=recorders, progress=bar.update if bar else None)
        info["summary"] = res.summary()
        try:
            info["physics"] = world.physics_summary()
        except Exception:  # pragma: no cover - informative only
            pass
    finally:
        with quiet_fds(1):
            world.close()
    write_s = sum(w.write_seconds for w in writers.values())
    render_s = sum(r.render_seconds for r in recorders)
    info.update({
        "frames": rec.frames,
        **_codec_info(writers.values()),
        "render_seconds": round(render_s, 3), "write_seconds": round(write_s, 3),
        "encode_seconds": round(sum(w.encode_seconds for w in writers.values()), 3),
        "write_share": round(write_s / max(render_s, 1e-9), 4),
        "wall_seconds": round(time.perf_counter() - t0, 2),
    })
    for key, w in writers.items():
        info[key] = str(w.path)
    return info


def _worlds(scenario: ScenarioConfig, robot: str, physics: Any, safety: Any):
    """(the PyBullet world, a maker of its twin, the layer's line): plain worlds, or with
    ``safety`` enabled the worlds with the avoidance layer and the robot's sensor geometry."""
    from robots.world import PyBulletWorld  # noqa: PLC0415 - evaluation may import robots

    if safety is None or not safety.enabled:
        return PyBulletWorld(scenario, robot, physics), (lambda: KinematicWorld(scenario)), "avoidance layer: off"
    from pssim.safety import SafeKinematicWorld  # noqa: PLC0415
    from robots.safety import SafePyBulletWorld, robot_geometry  # noqa: PLC0415
    from robots.spec import load_robot  # noqa: PLC0415

    geo = robot_geometry(safety, load_robot(robot))
    world = SafePyBulletWorld(scenario, robot, physics, safety=safety, geometry=geo)
    return world, (lambda: SafeKinematicWorld(scenario, geo)), geo.line()


def _pybullet_recorders(stack: contextlib.ExitStack, scenario: ScenarioConfig, opts: RenderOptions, steps: int,
                        out: Path | None, sbs: Path | None, twin: StateRecorder | None, radius: float,
                        robot_name: str, info: dict[str, Any]) -> tuple[dict[str, VideoWriter], list[RenderRecorder]]:
    """The video writers (entered on ``stack``) and their recorders: the PyBullet video at
    ``out`` (perspective camera ``opts.view``) and the side-by-side video at ``sbs`` (the
    twin's panel beside a PyBullet panel filmed through the twin panel's map camera). The
    renderers are built on the first frame; the first one's scene mirror is shared, and
    ``info`` gets the renderer chosen and why."""
    writers: dict[str, VideoWriter] = {}
    label = f"PyBullet  {scenario.N} x {robot_name}"
    recorders: list[RenderRecorder] = []
    made: dict[str, PyBulletRenderer] = {}  # the first renderer's mirror is shared

    def pybullet_renderer(w, camera) -> PyBulletRenderer:
        ov = Overlay(trail_length=opts.trail, arrival_radius=scenario.arrival_radius, dt=scenario.dt,
                     time_unit="s", label=label, steps=steps, heading_radius=radius,
                     heading_height=_body_top(w), agent_mark="arrow", scale_bar=(_bar(scenario), "m"))
        r = PyBulletRenderer(w.client, opts.width, opts.height, camera=camera, backend=opts.backend,
                             overlay=ov, ground_tile=_tile(scenario), look_height=radius * 0.7,
                             min_radius=max(6 * radius, 0.5 * scenario.R0), share=made.get("first"))
        made.setdefault("first", r)
        info["renderer"], info["renderer_reason"] = r.backend, r.backend_reason
        return r

    if out is not None:
        writers["video"] = stack.enter_context(
            VideoWriter(out, (opts.width, opts.height), opts.fps, opts.codec, overwrite=opts.overwrite))
        recorders.append(RenderRecorder(lambda w, o: pybullet_renderer(w, opts.view),
                                        [VideoSink(writers["video"])], every=opts.every))
    if sbs is not None:
        writers["side_by_side"] = stack.enter_context(
            VideoWriter(sbs, (2 * opts.width, opts.height), opts.fps, opts.codec, overwrite=opts.overwrite))
        twin_r = topdown_renderer(scenario, opts, steps, label="point-agent twin", agent_radius=radius,
                                  unit="m", grid_step=_tile(scenario), scale_length=_bar(scenario),
                                  ghosts=True)

        def side_by_side_renderer(w, o):
            cam = MapCamera(twin_r, eye_height=max(10.0, 20 * _body_top(w)))
            return SideBySideRenderer(twin, twin_r, pybullet_renderer(w, cam))

        recorders.append(RenderRecorder(side_by_side_renderer, [VideoSink(writers["side_by_side"])],
                                        every=opts.every))
    return writers, recorders


def _body_top(world) -> float:
    """Height of the robots' top (where the heading arrows are drawn), from the first body's AABB."""
    try:
        import pybullet as p  # noqa: PLC0415

        b = world.body_ids[0]
        tops = [p.getAABB(b, li, physicsClientId=world.client)[1][2]
                for li in range(-1, p.getNumJoints(b, physicsClientId=world.client))]
        return float(max(tops))
    except Exception:  # noqa: BLE001 - a guess is fine for an arrow
        return 1.4 * world.spec.footprint_radius


def _bar(scenario: ScenarioConfig) -> float:
    """Scale bar length, the same in both panels and for the whole video: a 'nice' length at
    least the start disc's diameter."""
    import math  # noqa: PLC0415

    x = max(2 * scenario.R0, 1e-3)
    e = 10 ** math.floor(math.log10(x))
    return min(m * e for m in (1, 2, 5, 10) if m * e >= x)


def _tile(scenario: ScenarioConfig) -> float:
    """Ground checker squares about a fifth of the start radius (a 'nice' length)."""
    import math  # noqa: PLC0415

    x = max(scenario.R0 / 5, 1e-3)
    e = 10 ** math.floor(math.log10(x))
    return min(m * e for m in (1, 2, 5, 10) if m * e >= x)


__all__ = ["RenderOptions", "WORLDS", "render_kinematic", "render_pybullet", "topdown_renderer", "PssimError"]
