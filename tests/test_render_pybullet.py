"""PyBullet frames: EGL plugin or forced TinyRenderer fallback, overlays, headless CLI, bad input."""
import json
import os
import subprocess
import sys

import numpy as np
import pytest

from evaluation.render.pybullet_camera import EGL_PLUGIN_ENV, PyBulletRenderer, RendererError
from evaluation.render.runs import RenderOptions, render_pybullet
from evaluation.render.video import read_video
from pssim.policy import Policy
from robots.world import PyBulletWorld, robot_scenario
from robots.spec import load_robot

SC = robot_scenario(load_robot("epuck"), 8, steps=30)


def _green(frame):  # the e-puck body colour (0.2, 0.6, 0.2)
    f = frame.astype(int)
    return (f[..., 1] - f[..., 2] > 40) & (f[..., 1] - f[..., 0] > 40)


def _frame(backend, monkeypatch=None):
    world = PyBulletWorld(SC, "epuck")
    try:
        obs = world.reset(0)
        r = PyBulletRenderer(world.client, 160, 120, camera="topdown", backend=backend, min_radius=0.3)
        try:
            return r.backend, r.backend_reason, r.render(obs)
        finally:
            r.close()
    finally:
        world.close()


def test_auto_renders_robots():
    backend, reason, f = _frame("auto")
    assert backend in ("egl", "tiny") and reason
    assert f.shape == (120, 160, 3) and f.std() > 5
    assert _green(f).sum() > 20  # robots are in the picture


def test_forced_fallback_when_plugin_cannot_load(monkeypatch):
    monkeypatch.setenv(EGL_PLUGIN_ENV, "/nonexistent/eglRenderer.so")
    backend, reason, f = _frame("auto")
    assert backend == "tiny" and "fallback" in reason
    assert _green(f).sum() > 20
    with pytest.raises(RendererError, match="egl requested"):
        _frame("egl")


def test_video_and_side_by_side(tmp_path, seeking_policy):
    out, sbs = tmp_path / "run.mp4", tmp_path / "sbs.mp4"
    info = render_pybullet(seeking_policy, SC, out, steps=30, opts=RenderOptions(width=160, height=120, every=5),
                           side_by_side=sbs)
    frames, _ = read_video(out)
    assert len(frames) == 7 == info["frames"] and frames[0].shape == (120, 160, 3)
    both, _ = read_video(sbs)
    assert len(both) == 7 and both[0].shape == (120, 320, 3)
    assert _green(both[-1][:, 160:]).sum() > 10 and both[-1][:, :160].std() > 5
    assert info["renderer"] in ("egl", "tiny") and 0 <= info["write_share"] < 1
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.mp4", "sbs.mp4"]


def _cli(*args, env=None):
    return subprocess.run([sys.executable, "-m", "pssim", *args], capture_output=True, text=True, timeout=120,
                          env=env)


def test_cli_headless_json(tmp_path, seeking_policy):
    pol = seeking_policy.save(tmp_path / "p.json")
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    proc = _cli("render", "--policy", str(pol), "--n", "8", "--steps", "12", "--size", "96x64", "--every", "3",
                "--out", str(tmp_path / "r.mp4"), "--json", env=env)
    assert proc.returncode == 0, proc.stderr
    info = json.loads(proc.stdout)  # one clean JSON document: no stray plugin output on stdout
    assert info["frames"] == 5 and (tmp_path / "r.mp4").stat().st_size > 0


@pytest.mark.parametrize("args,needle", [
    (["--view", "sideways"], "unknown view"),
    (["--codec", "nope"], "unknown codec"),
    (["--size", "0x480"], "must be positive"),
    (["--size=-64x48"], "must be positive"),
    (["--renderer", "vulkan"], "unknown renderer"),
])
def test_cli_bad_input(tmp_path, args, needle, seeking_policy):
    pol = seeking_policy.save(tmp_path / "p.json")
    out = tmp_path / "r.mp4"
    proc = _cli("render", "--policy", str(pol), "--n", "8", "--steps", "2", "--out", str(out), *args)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    lines = [ln for ln in proc.stderr.splitlines() if ln.strip() and not ln.startswith("pybullet build")]
    assert len(lines) == 1 and needle in lines[0], proc.stderr
    assert [p.name for p in tmp_path.iterdir()] == ["p.json"]


def test_cli_unwritable_and_existing_output(tmp_path, seeking_policy):
    pol = seeking_policy.save(tmp_path / "p.json")
    proc = _cli("render", "--policy", str(pol), "--n", "8", "--steps", "2", "--out", str(tmp_path / "no" / "r.mp4"))
    assert proc.returncode == 2 and "does not exist" in proc.stderr
    (tmp_path / "r.mp4").write_bytes(b"keep")
    proc = _cli("render", "--policy", str(pol), "--n", "8", "--steps", "2", "--out", str(tmp_path / "r.mp4"))
    assert proc.returncode == 2 and "--force" in proc.stderr
    assert (tmp_path / "r.mp4").read_bytes() == b"keep"


def test_kinematic_world_cli(tmp_path, seeking_policy):
    pol = seeking_policy.save(tmp_path / "p.json")
    proc = _cli("render", "--world", "kinematic", "--policy", str(pol), "--n", "50", "--steps", "20",
                "--size", "128x96", "--out", str(tmp_path / "k.avi"), "--codec", "mjpg", "--json")
    assert proc.returncode == 0, proc.stderr
    frames, _ = read_video(tmp_path / "k.avi")
    assert len(frames) == 21 and frames[0].shape == (96, 128, 3)
