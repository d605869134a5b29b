"""pssim demo end to end at a reduced size: every file it names exists, decodes and holds sane values."""
import csv
import json
import math
import subprocess
import sys
from pathlib import Path

import cv2
import pytest

from pssim.rollout import rollout

N, STEPS, EVERY, W, H = 8, 40, 4, 320, 240  # --fast: 320x240, every 4th step
FRAMES = STEPS // EVERY + 1  # step 0 included


@pytest.fixture(scope="module")
def demo(tmp_path_factory, request):
    from pssim.policy import Policy, target_seeking_H

    tmp = tmp_path_factory.mktemp("demo")
    pol = Policy(target_seeking_H()).save(tmp / "p.json")
    out = tmp / "demo"
    cmd = [sys.executable, "-m", "pssim", "demo", "--fast", "--n", str(N), "--steps", str(STEPS), "--policy",
           str(pol), "--out", str(out), "--json", "--no-progress"]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=180)
    assert proc.returncode == 0, proc.stderr
    return {"out": out, "cmd": cmd, "summary": json.loads(proc.stdout), "policy": Policy(target_seeking_H())}


def _geometry():
    from evaluation.validate import VALIDATE_SAFETY
    from robots.safety import robot_geometry
    from robots.spec import load_robot

    return robot_geometry(VALIDATE_SAFETY, load_robot("epuck"))


def _twin_world():
    # the demo runs the avoidance layer in both worlds, as validate does
    from pssim.safety import SafeKinematicWorld
    from robots.spec import load_robot
    from robots.world import robot_scenario

    return SafeKinematicWorld(robot_scenario(load_robot("epuck"), N, steps=STEPS), _geometry())


def _pybullet_world():
    from evaluation.validate import VALIDATE_SAFETY
    from robots.safety import SafePyBulletWorld
    from robots.spec import load_robot
    from robots.world import robot_scenario

    return SafePyBulletWorld(robot_scenario(load_robot("epuck"), N, steps=STEPS), "epuck", safety=VALIDATE_SAFETY,
                             geometry=_geometry())


def _key_figures(summary):
    """The demo summary's figures of one run: rounded to 3 places, the first arrival in seconds."""
    out = {k: round(summary[k], 3) if isinstance(summary[k], float) else summary[k]
           for k in ("polarization_aligned", "polarization_steady_mean", "elongation_steady", "elongation_peak",
                     "arrived_fraction", "final_centroid_distance")}
    fa = summary["first_arrival"]
    out["first_arrival_s"] = None if fa is None else round(fa * 0.1, 1)
    return out


def _decode(path):
    cap = cv2.VideoCapture(str(path))
    assert cap.isOpened(), f"cannot open {path}"
    size = (int(cap.get(cv2.CAP_PROP_FRAME_WIDTH)), int(cap.get(cv2.CAP_PROP_FRAME_HEIGHT)))
    fps = cap.get(cv2.CAP_PROP_FPS)
    frames = []
    while True:
        ok, frame = cap.read()
        if not ok:
            break
        frames.append(frame)
    cap.release()
    return frames, size, fps


@pytest.mark.parametrize("key, width", [("pybullet_video", W), ("side_by_side_video", 2 * W)])
def test_videos_decode_with_the_requested_size(demo, key, width):
    path = Path(demo["summary"]["files"][key])
    assert path.parent == demo["out"] and path.is_file()
    frames, size, fps = _decode(path)
    assert len(frames) == FRAMES > 0
    assert size == (width, H) and all(f.shape == (H, width, 3) for f in frames)
    assert fps == pytest.approx(demo["summary"]["fps"])
    assert frames[0].std() > 1.0 and frames[-1].std() > 1.0  # not blank frames
    assert not (frames[0] == frames[-1]).all()  # the robots move


def test_summary_json_on_stdout_and_on_disk(demo):
    s = demo["summary"]
    disk = json.loads((demo["out"] / "demo.json").read_text())
    assert disk["n"] == s["n"] == N and disk["steps"] == s["steps"] == STEPS
    assert {"folder", "files", "robot", "renderer", "frames", "size", "fps", "every", "video_run", "twin_run",
            "validation", "physics", "policy_provenance", "wall_seconds"} <= set(s)
    assert s["robot"] == "epuck" and s["frames"] == FRAMES and s["size"] == [W, H] and s["every"] == EVERY
    assert s["seconds_simulated"] == pytest.approx(STEPS * 0.1)
    assert 0 < s["wall_seconds"] < 180
    # both runs' figures are those of the same rollouts made here (seed 0, the demo's scenario),
    # rounded as the summary rounds them (issue 27: only their ranges were checked)
    for run, make in (("twin_run", _twin_world), ("video_run", _pybullet_world)):
        world = make()
        try:
            again = _key_figures(rollout(world, demo["policy"], STEPS, 0).summary())
        finally:
            getattr(world, "close", lambda: None)()
        assert s[run] == again, run
    assert s["safety"].startswith("avoidance layer: on (8 proximity sensors")
    v = s["validation"]
    assert isinstance(v["passed"], bool) and v["seeds"] == [0]
    assert v["verdicts"] and all(line.split()[0] in ("PASS", "FAIL", "INCONCLUSIVE") for line in v["verdicts"])
    assert v["passed"] == all(line.startswith("PASS") for line in v["verdicts"])
    # one seed gives no interval: no interval verdict passes, so the validation cannot
    interval = [ln for ln in v["verdicts"] if "too few seeds" in ln]
    assert len(interval) >= 10 and all(ln.startswith("INCONCLUSIVE ") for ln in interval)
    assert v["passed"] is False and v["outcome"] in ("INCONCLUSIVE", "FAIL")
    p = s["physics"]
    assert 0.0 <= p["saturated_fraction"] <= 1.0 and p["tipped_robots"] >= 0 and p["periods"] == STEPS


def test_validation_files_are_valid(demo):
    files = demo["summary"]["files"]
    for key in ("json", "markdown", "png", "csv"):
        assert Path(files[key]).is_file() and Path(files[key]).parent == demo["out"] / "validation", key
    rep = json.loads(Path(files["json"]).read_text())
    assert rep["format"] == "pssim-validation" and rep["passed"] == demo["summary"]["validation"]["passed"]
    assert set(rep["runs"]) == {"kinematic", "pybullet"} and rep["steps"] == STEPS
    assert [v["line"] for v in rep["verdicts"]] == demo["summary"]["validation"]["verdicts"]
    md = Path(files["markdown"]).read_text()
    assert md.startswith("# Validation") and "epuck" in md
    img = cv2.imread(files["png"])
    assert img is not None and img.shape[0] > 100 and img.shape[1] > 100 and img.std() > 1.0
    with open(files["csv"], newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == STEPS + 1
    assert all(0.0 <= float(r["kinematic_polarization"]) <= 1.0 for r in rows)
    assert all(math.isfinite(float(r["pybullet_polarization"])) for r in rows)


def test_a_second_run_refuses_the_folder(demo):
    again = subprocess.run(demo["cmd"], capture_output=True, text=True, timeout=180)
    assert again.returncode == 2 and "--force" in again.stderr and again.stderr.count("\n") == 1
    assert json.loads((demo["out"] / "demo.json").read_text())["n"] == N
