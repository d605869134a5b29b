"""Rendering speed: frames per second at a frame size for each renderer, and the video-write share.

    python benchmarks/bench_render.py                 # 640x480, 20 and 100 robots, egl + tiny + 2D
    python benchmarks/bench_render.py --frames 10 --n 20

For each (renderer, N): the PyBullet world with N e-pucks (robot_scenario), stepped between
frames (untimed); timed are the frame (mirror sync + getCameraImage + overlays) and, apart, the
caller's time in writing it to the default .mp4 file (H.264 through PyAV; mp4v with --codec mp4v
or without PyAV); overlays as ``pssim render`` draws them (legend, placed target label, heading
arrows and a ground scale bar on PyBullet frames), camera ``fixed``. The 2D renderer draws the point-agent world with
the same overlays. Each case runs twice with the same frames: encoding in the caller's thread
(``threaded=False``, as before) and in the writer thread (the default), where the write time is
the time blocked on a full queue plus the final flush at close. "frames/s with writing" is
frames / (render + write time) of each run; the untimed stepping between frames also leaves
the writer thread time to encode, as it does in a real render. Prints a Markdown table; --json
prints the rows.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

import numpy as np

from evaluation.render.overlay import Overlay
from evaluation.render.pybullet_camera import PyBulletRenderer
from evaluation.render.topdown import TopDownRenderer
from evaluation.render.video import VideoWriter
from pssim.kinematic import KinematicWorld
from robots.world import PyBulletWorld, robot_scenario
from robots.spec import load_robot


def _run(renderer: str, n: int, frames: int, size: tuple[int, int], steps_between: int, threaded: bool,
         codec: str | None = None) -> dict:
    w, h = size
    sc = robot_scenario(load_robot("epuck"), n, steps=10_000)
    world = KinematicWorld(sc) if renderer == "2d" else PyBulletWorld(sc, "epuck")
    obs = world.reset(0)
    if renderer == "2d":
        ov = Overlay(trail_length=30, arrival_radius=sc.arrival_radius, dt=sc.dt, time_unit="s", label="bench")
        r = TopDownRenderer(w, h, agent_radius=0.035, overlay=ov, length_unit="m")
    else:
        ov = Overlay(trail_length=30, arrival_radius=sc.arrival_radius, dt=sc.dt, time_unit="s", label="bench",
                     heading_radius=0.035, heading_height=0.05, agent_mark="arrow", scale_bar=(1.0, "m"))
        r = PyBulletRenderer(world.client, w, h, backend=renderer, overlay=ov, min_radius=0.3, look_height=0.025)
    rng = np.random.default_rng(0)
    render_s = 0.0
    with tempfile.TemporaryDirectory() as d:
        with VideoWriter(Path(d) / "b.mp4", (w, h), 30, codec, threaded=threaded) as vw:
            r.render(obs)  # warm-up (plugin start, first frame)
            for _ in range(frames):
                for _ in range(steps_between):
                    world.apply_turns(rng.normal(0, 0.05, n))
                    obs = world.step()
                    ov.observe(obs)
                t0 = time.perf_counter()
                frame = r.render(obs)
                render_s += time.perf_counter() - t0
                vw.write(frame)
    out = {"backend": getattr(r, "backend", "opencv-2d"), "codec": vw.codec_name, "render_s": render_s, "write_s": vw.write_seconds,
           "encode_s": vw.encode_seconds, "sync_s": getattr(r, "sync_seconds", 0.0)}
    if hasattr(r, "close"):
        r.close()
    world.close()
    return out


def bench(renderer: str, n: int, frames: int, size: tuple[int, int], steps_between: int = 3,
          codec: str | None = None) -> dict:
    plain = _run(renderer, n, frames, size, steps_between, threaded=False, codec=codec)
    thr = _run(renderer, n, frames, size, steps_between, threaded=True, codec=codec)
    return {"renderer": plain["backend"], "codec": plain["codec"], "asked": renderer, "n": n, "size": f"{size[0]}x{size[1]}", "frames": frames,
            "fps": round(frames / plain["render_s"], 2), "ms_per_frame": round(1000 * plain["render_s"] / frames, 2),
            "mirror_sync_ms_per_frame": round(1000 * plain["sync_s"] / (frames + 1), 2),
            "encode_ms_per_frame": round(1000 * plain["encode_s"] / frames, 2),
            "write_share_unthreaded": round(plain["write_s"] / plain["render_s"], 4),
            "write_ms_per_frame": round(1000 * thr["write_s"] / frames, 2),
            "write_share": round(thr["write_s"] / thr["render_s"], 4),
            "fps_with_writing_unthreaded": round(frames / (plain["render_s"] + plain["write_s"]), 2),
            "fps_with_writing": round(frames / (thr["render_s"] + thr["write_s"]), 2)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=20)
    ap.add_argument("--n", type=int, nargs="+", default=[20, 100])
    ap.add_argument("--size", default="640x480")
    ap.add_argument("--renderers", nargs="+", default=["egl", "tiny", "2d"])
    ap.add_argument("--codec", help="video codec (default: the writer's for .mp4, h264 with PyAV)")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    size = tuple(int(x) for x in args.size.split("x"))
    rows = [bench(r, n, args.frames, size, codec=args.codec) for r in args.renderers for n in args.n]
    if args.json:
        print(json.dumps(rows))
        return
    print("| renderer | codec | robots | size | frames/s | ms/frame | of which mirror sync | encode ms/frame | "
          "write share, unthreaded | blocked in write ms/frame, threaded | write share, threaded | "
          "frames/s with writing, unthreaded | frames/s with writing, threaded |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for x in rows:
        print(f"| {x['renderer']} | {x['codec']} | {x['n']} | {x['size']} | {x['fps']} | {x['ms_per_frame']} | "
              f"{x['mirror_sync_ms_per_frame']} | {x['encode_ms_per_frame']} | {100 * x['write_share_unthreaded']:.1f}% | "
              f"{x['write_ms_per_frame']} | {100 * x['write_share']:.1f}% | {x['fps_with_writing_unthreaded']} | "
              f"{x['fps_with_writing']} |")

if __name__ == "__main__":
    main()
