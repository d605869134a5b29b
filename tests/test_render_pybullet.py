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


# -- the side-by-side panels are maps at one scale (issue 26, defect 2) --------------------------
def _side_by_side_first_frame(tmp_path, monkeypatch, policy, n=12, size=(640, 480)):
    """The two panels of the first side-by-side frame as rendered (before encoding); the
    divider's column on each side is overwritten with white."""
    from evaluation.render.video import VideoWriter

    kept = []
    write = VideoWriter.write

    def keep(self, frame):
        if self.path.name == "sbs.mp4":
            kept.append(frame.copy())
        return write(self, frame)

    monkeypatch.setattr(VideoWriter, "write", keep)
    sc = robot_scenario(load_robot("epuck"), n, steps=2)
    render_pybullet(policy, sc, None, steps=2, opts=RenderOptions(width=size[0], height=size[1], every=2),
                    side_by_side=tmp_path / "sbs.mp4")
    w = size[0]
    return kept[0][:, :w], kept[0][:, w:]


def _peaks(profile, rel=0.5):
    """Centres (weighted) of the runs of a 1D profile above ``rel`` of its maximum."""
    on = profile > rel * profile.max()
    out, i = [], 0
    while i < len(on):
        if on[i]:
            j = i
            while j < len(on) and on[j]:
                j += 1
            idx = np.arange(i, j)
            out.append(float((idx * profile[i:j]).sum() / profile[i:j].sum()))
            i = j
        else:
            i += 1
    return np.array(out)


def _grid_lines(panel, axis, rows, cols):
    """Where the ground's world lines x = k * tile (axis 1) or y = k * tile (axis 0) are drawn,
    in pixel-index coordinates: the twin's grid lines, or the checker edges of the PyBullet
    ground (an edge between pixels i and i + 1 is at i + 0.5)."""
    g = panel[rows, cols].astype(float).mean(axis=2)
    if (np.abs(np.diff(g, axis=axis)) > 12).mean() > 0.05:  # a checker: its edges
        prof = np.median(np.abs(np.diff(g, axis=axis)), axis=1 - axis)
        return _peaks(prof) + 0.5 + (cols.start if axis == 1 else rows.start)
    prof = np.median(g.max() - g, axis=1 - axis)  # thin dark lines on a light ground
    return _peaks(prof) + (cols.start if axis == 1 else rows.start)


def _blobs(panel, mask):
    """Pixels of the mask's connected parts that lie on the light ground (not the legend's icons)."""
    import cv2

    n, lab, stats, _ = cv2.connectedComponentsWithStats(mask.astype(np.uint8))
    gray = panel.astype(float).mean(axis=2)
    keep = np.zeros_like(mask)
    for i in range(1, n):
        x, y, w, h, _ = stats[i]
        box = (slice(max(y - 3, 0), y + h + 3), slice(max(x - 3, 0), x + w + 3))
        around = gray[box][lab[box] != i]
        if around.size and np.median(around) > 170:
            keep |= lab == i
    ys, xs = np.nonzero(keep)
    return np.column_stack([xs, ys]).astype(float)


def test_side_by_side_panels_map_the_same_world_points_to_the_same_pixels(tmp_path, monkeypatch, seeking_policy):
    left, right = _side_by_side_first_frame(tmp_path, monkeypatch, seeking_policy)
    # the same world lines (multiples of the ground tile) at the same pixels, at one spacing over the
    # whole panel: top half and bottom half (a perspective view grows its squares down the frame)
    for axis, bands in ((1, [(slice(110, 215), slice(20, 600)), (slice(215, 320), slice(20, 600))]),
                        (0, [(slice(110, 300), slice(180, 330)), (slice(110, 300), slice(330, 480))])):
        spacings = []
        for rows, cols in bands:
            a, b = _grid_lines(left, axis, rows, cols), _grid_lines(right, axis, rows, cols)
            assert len(a) >= 8 and len(b) >= 8, (axis, a, b)
            sa, sb = np.median(np.diff(a)), np.median(np.diff(b))
            assert sb == pytest.approx(sa, rel=0.02), (axis, rows, cols, sa, sb)
            spacings.append(sb)
            # every line of the twin has the PyBullet ground's edge on it (within a pixel)
            off = np.abs(b[None, :] - a[:, None]).min(axis=1)
            assert off.max() <= 1.0, (axis, a, b)
        assert spacings[1] == pytest.approx(spacings[0], rel=0.02)
    # the robots where the twin's agents are (step 0: the same start positions in both worlds): the
    # green bodies on the right, the blue triangles on the left
    f = right.astype(int)
    robots = _blobs(right, (f[..., 1] - f[..., 2] > 40) & (f[..., 1] - f[..., 0] > 40))
    f = left.astype(int)
    agents = _blobs(left, (f[..., 0] - f[..., 2] > 80) & (f[..., 0] - f[..., 1] > 40))
    assert len(robots) > 12 * 10 and len(agents) > 12 * 10
    width = left.shape[1]
    assert np.abs(robots.mean(axis=0) - agents.mean(axis=0)).max() < 0.02 * width, (robots.mean(0), agents.mean(0))
