"""pssim demo end to end at a reduced size."""
import json
import subprocess
import sys

from evaluation.render.video import read_video


def test_demo_end_to_end(tmp_path, seeking_policy):
    pol = seeking_policy.save(tmp_path / "p.json")
    out = tmp_path / "demo"
    cmd = [sys.executable, "-m", "pssim", "demo", "--fast", "--n", "8", "--steps", "40", "--policy", str(pol),
           "--out", str(out), "--json", "--no-progress"]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    s = json.loads(proc.stdout)
    frames, _ = read_video(s["files"]["pybullet_video"])
    assert len(frames) == 11 and frames[0].shape == (240, 320, 3)
    both, _ = read_video(s["files"]["side_by_side_video"])
    assert len(both) == 11 and both[0].shape == (240, 640, 3)
    for key in ("json", "markdown", "png"):
        assert (out / "validation").exists() and s["files"][key]
    assert (out / "demo.json").exists() and s["validation"]["verdicts"]
    # a second run refuses the folder without --force, and leaves it as it was
    again = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert again.returncode == 2 and "--force" in again.stderr
    assert json.loads((out / "demo.json").read_text())["n"] == 8
