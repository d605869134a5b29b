"""The 2D renderer and the overlays, on the point-agent world; camera maths."""
import numpy as np
import pybullet as p
import pytest

from evaluation.render.camera import CameraPose, ViewError, make_camera
from evaluation.render.overlay import Overlay
from evaluation.render.recorder import RenderRecorder, VideoSink
from evaluation.render.topdown import TopDownRenderer
from evaluation.render.video import VideoWriter, read_video
from pssim.config import ScenarioConfig
from pssim.kinematic import KinematicWorld
from pssim.rollout import rollout

SC = ScenarioConfig(N=30, R0=50.0, target=(300.0, 200.0), steps=40, arrival_radius=20.0)


def _yellow(frame):
    f = frame.astype(int)
    return (f[..., 2] - f[..., 0] > 80) & (f[..., 1] - f[..., 0] > 50)


def test_overlay_present_on_frames(seeking_policy, tmp_path):
    r = TopDownRenderer(320, 240, overlay=Overlay(arrival_radius=20.0, label="twin"))
    out = tmp_path / "k.mp4"
    with VideoWriter(out, (320, 240), 10) as w:
        rec = RenderRecorder(lambda world, obs: r, [VideoSink(w)], every=4)
        rollout(KinematicWorld(SC), seeking_policy, 40, 0, observers=[rec])
    frames, _ = read_video(out)
    assert len(frames) == 11 and frames[0].shape == (240, 320, 3)
    f = frames[-1]
    assert f.std() > 10  # not blank
    assert _yellow(f).sum() > 30  # the motion-aligned box
    assert (f[8:60, 8:100].mean(axis=-1) < 150).mean() > 0.3  # the dark text panel
    assert r.overlay.last_metrics["polarization"] > 0.5


def test_thousands_of_agents_fast(seeking_policy):
    import time
    sc = ScenarioConfig(N=2000, R0=300.0)
    w = KinematicWorld(sc)
    obs = w.reset(0)
    r = TopDownRenderer(320, 240, overlay=Overlay(trail_length=10))
    r.render(obs)
    t0 = time.perf_counter()
    for _ in range(5):
        obs = w.step()
        r.render(obs)
    assert (time.perf_counter() - t0) / 5 < 0.25


def test_views_and_bad_view():
    obs = KinematicWorld(SC).reset(1)
    for v in ("follow", "fixed", "topdown", "chase"):
        f = TopDownRenderer(80, 60, view=v, overlay=Overlay()).render(obs)
        assert f.shape == (60, 80, 3)
    with pytest.raises(ViewError, match="unknown view"):
        TopDownRenderer(80, 60, view="sideways")


def test_camera_matrices_match_pybullet():
    pose = CameraPose(np.array([0.3, -2, 1.5]), np.array([0.1, 0.2, 0.0]), np.array([0, 0, 1.0]), 50, 0.01, 100)
    view, proj = pose.pybullet_matrices(640, 480)
    np.testing.assert_allclose(view, p.computeViewMatrix([0.3, -2, 1.5], [0.1, 0.2, 0], [0, 0, 1]), atol=1e-6)
    np.testing.assert_allclose(proj, p.computeProjectionMatrixFOV(50, 640 / 480, 0.01, 100), atol=1e-5)
    px, ok = pose.project(np.array([[0.1, 0.2]]), 640, 480)
    assert ok[0] and np.allclose(px[0], [320, 240])


def test_follow_camera_keeps_group_framed():
    w = KinematicWorld(SC)
    obs = w.reset(0)
    cam = make_camera("follow", min_radius=10.0)
    for _ in range(30):
        w.apply_turns(np.zeros(SC.N))
        obs = w.step()
        pose = cam.pose(obs.t, obs.positions, obs.headings, obs.target)
        px, ok = pose.project(obs.positions, 640, 480)
        assert ok.all() and (px >= 0).all() and (px[:, 0] < 640).all() and (px[:, 1] < 480).all()


def _run_frames(policy, view, steps=40, **kw):
    r = TopDownRenderer(320, 240, view=view, overlay=Overlay(arrival_radius=20.0, label="twin"), **kw)
    seen = []

    def sink(frame, obs):
        seen.append((r.scale, r.grid_step, r.scale_bar_box, dict(r.overlay.last_boxes), obs))

    rec = RenderRecorder(lambda world, obs: r, [sink], every=4)
    rollout(KinematicWorld(SC), policy, steps, 0, observers=[rec])
    return r, seen


def test_default_view_frames_the_whole_run_at_one_scale(seeking_policy):
    r, seen = _run_frames(seeking_policy, "fixed")
    assert r.view == TopDownRenderer(64, 48).view == "fixed"  # the default
    assert len({s[0] for s in seen}) == 1 and len({s[1] for s in seen}) == 1  # scale and bar constant
    assert len({s[2] for s in seen}) == 1
    first = seen[0][4]
    px, _ = r.project(np.vstack([first.positions, np.asarray(first.target)[None, :]]))
    assert (px >= 0).all() and (px[:, 0] < 320).all() and (px[:, 1] < 240).all()  # start and target in frame


def test_follow_view_keeps_the_scale_bar_length(seeking_policy):
    r, seen = _run_frames(seeking_policy, "follow", scale_length=100.0)
    assert len({s[1] for s in seen}) == 1  # grid step chosen once
    assert len({s[0] for s in seen}) > 1  # while the zoom changes


def test_labels_avoid_each_other_and_sit_away_from_the_group(seeking_policy):
    r, seen = _run_frames(seeking_policy, "fixed")
    for _, _, bar, boxes, obs in seen:
        names = list(boxes)
        assert {"text", "legend", "target"} <= set(names)
        for i, a in enumerate(names):
            for b in names[i + 1:]:
                ra, rb = boxes[a], boxes[b]
                assert not (ra[0] < rb[2] and rb[0] < ra[2] and ra[1] < rb[3] and rb[1] < ra[3]), (a, b, ra, rb)
    # at the start the group is away from the target: the label is on the far side of the target
    _, _, _, boxes, obs = seen[0]
    tp, _ = r.project(np.asarray(obs.target, float)[None, :])
    cp, _ = r.project(obs.positions.mean(axis=0)[None, :])
    lab = boxes["target"]
    centre = np.array([(lab[0] + lab[2]) / 2, (lab[1] + lab[3]) / 2])
    assert np.dot(centre - tp[0], tp[0] - cp[0]) > 0
