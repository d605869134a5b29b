"""The core never reaches pybullet, OpenCV, matplotlib, robots or evaluation."""
import subprocess
import sys

CORE = ["pssim.config", "pssim.world", "pssim.kinematic", "pssim.percept", "pssim.policy", "pssim.learning",
        "pssim.kernels", "pssim.training", "pssim.rollout", "pssim.metrics", "pssim.interpret", "pssim.bench",
        "pssim.world_check", "pssim.baselines.vicsek", "pssim.baselines.dqn"]


def test_core_imports_stay_light():
    code = ("import sys\n" + "".join(f"import {m}\n" for m in CORE) +
            "bad = [m for m in ('pybullet', 'cv2', 'matplotlib', 'robots', 'evaluation', 'yourdfpy') if m in sys.modules]\n"
            "print(','.join(bad))\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "", f"core modules pulled in: {out.stdout.strip()}"
