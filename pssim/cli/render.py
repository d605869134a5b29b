"""``pssim render`` and ``pssim demo``: videos of both worlds and the quick-start demo.

OpenCV, PyBullet and the robots/evaluation packages are imported inside the handlers, so the
rest of the CLI works without the video extra.
"""

from __future__ import annotations

import json
import sys

from ..errors import PssimError
from .common import nonneg_int, positive_float, positive_int, seed_int, world_choice

VIEWS = ("fixed", "follow", "topdown", "chase")


class RenderOptionError(PssimError, ValueError):
    """A render/demo command-line value is malformed."""


#: the smallest frame a video is drawn in (below it the overlays' legend no longer fits: 10x10
#: broke the legend's drawing) and the largest (8K UHD, to bound memory)
MIN_SIZE = (64, 48)
MAX_SIZE = (7680, 4320)


def parse_size(text: str) -> tuple[int, int]:
    """'640x480' -> (640, 480), each side within :data:`MIN_SIZE` and :data:`MAX_SIZE`."""
    parts = str(text).lower().replace("*", "x").split("x")
    try:
        w, h = (int(p) for p in parts)
    except ValueError:
        raise RenderOptionError(f"--size must look like 640x480, got {text!r}") from None
    if w <= 0 or h <= 0:
        raise RenderOptionError(f"--size must be positive, got {text}")
    if not (MIN_SIZE[0] <= w <= MAX_SIZE[0] and MIN_SIZE[1] <= h <= MAX_SIZE[1]):
        raise RenderOptionError(f"--size must be from {MIN_SIZE[0]}x{MIN_SIZE[1]} (room for the overlays) to "
                                f"{MAX_SIZE[0]}x{MAX_SIZE[1]}, got {text}")
    return w, h


def register(sub) -> None:
    p = sub.add_parser("render", help="write a video of a run (PyBullet robots or point agents)",
                       description="Render a frozen policy's run to a video with overlays (time, polarization, "
                                   "elongation, the motion-aligned box, the target, fading trails).")
    p.add_argument("--policy", help="policy file (default: the shipped default policy)")
    from .options import add_controller_options

    add_controller_options(p)
    p.add_argument("--world", type=world_choice, choices=("pybullet", "point"), default="pybullet",
                   help="pybullet: robots in physics; point: point agents, the world pssim train learns in "
                        "(default pybullet; the old name kinematic still works and warns)")
    p.add_argument("--robot", default="epuck", help="shipped robot name or URDF path (pybullet world; default epuck)")
    p.add_argument("--n", type=int, default=20, help="agents / robots (default 20)")
    p.add_argument("--steps", type=int, default=600, help="control steps (default 600)")
    p.add_argument("--seed", type=seed_int("--seed"), default=0, help="scenario seed: start positions and headings (default 0)")
    p.add_argument("--preset", default="paper", help="scenario preset of the point world (default paper)")
    p.add_argument("--out", required=True, help="video file (.mp4, .avi, .mkv)")
    p.add_argument("--side-by-side", metavar="FILE",
                   help="also write the point-agent twin next to the PyBullet run (pybullet world)")
    p.add_argument("--safety", choices=["on", "off"], default="off",
                   help="the avoidance layer in both worlds, as validate runs it (pybullet world; default off)")
    _add_video_options(p)
    p.add_argument("--camera", "--view", dest="view", default="fixed", metavar="VIEW",
                   help="camera: fixed frames the whole run (start disc and target) at one scale, north up; "
                        "follow tracks and zooms on the group; topdown follows from straight above; chase "
                        "follows behind the group (default fixed)")
    p.add_argument("--renderer", default="auto", help="PyBullet renderer: auto (EGL plugin, else TinyRenderer), "
                                                        "egl, tiny (default auto)")
    p.add_argument("--trail", type=nonneg_int("--trail"), default=30, help="trail length in frames (0 = none; default 30)")
    p.add_argument("--force", action="store_true", help="overwrite existing output files")
    p.add_argument("--json", action="store_true", help="print one JSON summary on stdout")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_render)

    d = sub.add_parser("demo", help="the quick start: 20 e-pucks and their twin, videos and validation report",
                       description="Run the shipped default policy on 20 e-pucks in PyBullet and on their point-agent "
                                   "twin; write the PyBullet video, the side-by-side video and the validation "
                                   "report into one folder.")
    d.add_argument("--out", default="pssim-demo", help="output folder (default ./pssim-demo)")
    d.add_argument("--policy", help="policy file (default: the shipped default policy)")
    d.add_argument("--n", type=int, help="robots (default 20)")
    d.add_argument("--steps", type=int, help="control steps (default 600 = 60 s)")
    d.add_argument("--seeds", type=int, help="validation seeds (default 2; --fast: 1)")
    d.add_argument("--fast", action="store_true", help="reduced size: 320x240, every 4th step, 1 validation seed")
    d.add_argument("--force", action="store_true", help="overwrite an existing output folder")
    d.add_argument("--json", action="store_true", help="print one JSON summary on stdout")
    d.add_argument("--no-progress", action="store_true", help="no progress bar")
    d.set_defaults(func=cmd_demo)


def _add_video_options(p) -> None:
    g = p.add_argument_group("video")
    g.add_argument("--size", default="640x480", help="frame size WIDTHxHEIGHT (default 640x480)")
    g.add_argument("--fps", type=positive_float("--fps"), default=30.0, help="frames per second of the file (default 30)")
    g.add_argument("--every", type=positive_int("--every"), default=1, help="render every k-th control step (default 1)")
    g.add_argument("--codec", help="h264 (via PyAV; plays in browsers), mp4v, mjpg, xvid (.avi), ffv1 (.mkv) "
                                    "(default: h264 for .mp4/.mov/.mkv, falling back to mp4v with a warning "
                                    "when PyAV is missing; mjpg for .avi)")


def _load_policy(path):
    from ..policy import load_policy

    return load_policy(path)


def cmd_render(args) -> int:
    from evaluation.render.runs import RenderOptions, render_kinematic, render_pybullet

    w, h = parse_size(args.size)
    opts = RenderOptions(width=w, height=h, fps=args.fps, every=args.every, view=args.view, codec=args.codec,
                         backend=args.renderer, trail=args.trail, overwrite=args.force)
    if args.n is not None and args.n < 2:
        raise RenderOptionError(f"--n must be >= 2, got {args.n}")
    if args.steps < 1:
        raise RenderOptionError(f"--steps must be >= 1, got {args.steps}")
    progress = not (args.no_progress or args.json) and sys.stderr.isatty()
    from .options import controller_arg

    ctrl = controller_arg(args)
    policy = ctrl if ctrl is not None else _load_policy(args.policy)
    k = getattr(policy, "k", 0)
    if k >= args.n:
        raise RenderOptionError(f"the {'controller' if ctrl is not None else 'policy'} looks at k = {k} neighbours: "
                                f"--n must be larger than {k}")
    if args.world == "point":
        if args.side_by_side:
            raise RenderOptionError("--side-by-side pairs a PyBullet run with its twin: use --world pybullet")
        if args.safety == "on":
            raise RenderOptionError("--safety runs the avoidance layer on robots: use --world pybullet")
        from ..config import load_preset

        cfg = load_preset(args.preset).replace(scenario={"N": args.n, "steps": args.steps})
        info = render_kinematic(policy, cfg.scenario, args.out, steps=args.steps, seed=args.seed, opts=opts,
                                progress=progress)
    else:
        from robots.world import robot_scenario
        from robots.spec import load_robot

        scenario = robot_scenario(load_robot(args.robot), args.n, steps=args.steps)
        from ..config.safety import SafetyConfig

        info = render_pybullet(policy, scenario, args.out, robot=args.robot, steps=args.steps, seed=args.seed,
                               opts=opts, side_by_side=args.side_by_side, progress=progress,
                               safety=SafetyConfig(enabled=args.safety == "on"))
    if args.json:
        print(json.dumps(info, default=str))
        return 0
    s = info.get("summary", {})
    where = f"renderer {info['renderer']} ({info.get('renderer_reason', '')})" if "renderer_reason" in info else \
        "OpenCV 2D renderer"
    print(f"wrote {info['video']}: {info['frames']} frames {w}x{h} at {opts.fps:g} fps, {info['codec']}, {where}")
    if info.get("codec_note"):
        print(f"  note: {info['codec_note']}")
    if "side_by_side" in info:
        print(f"wrote {info['side_by_side']}: point-agent twin | PyBullet, {2 * w}x{h}")
    print(f"  rendering {info['render_seconds']:.1f} s, video writing {info['write_seconds']:.1f} s "
          f"({100 * info['write_share']:.1f}% of rendering), total {info['wall_seconds']:.1f} s")
    if s:
        pol = s.get("polarization_aligned", s.get("polarization_final"))
        print(f"  polarization@t100 {pol:.3f}, elongation (steady) {s.get('elongation_steady') or float('nan'):.2f}, "
              f"arrived {s.get('arrived_fraction', 0):.2f}")
    return 0


def cmd_demo(args) -> int:
    from evaluation.demo import DemoSettings, format_summary, run_demo

    kw = {k: v for k, v in (("n", args.n), ("steps", args.steps), ("seeds", args.seeds)) if v is not None}
    settings = DemoSettings.fast(**kw) if args.fast else DemoSettings(**kw)
    progress = not (args.no_progress or args.json)
    policy = None if args.policy is None else _load_policy(args.policy)
    summary = run_demo(args.out, policy=policy, settings=settings, force=args.force, progress=progress)
    if args.json:
        print(json.dumps(summary, default=str))
    else:
        print(format_summary(summary))
    return 0
