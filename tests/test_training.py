"""Training: determinism, resume gives the bit-identical H, output folders are protected."""
import json

import numpy as np
import pytest

from pssim.config import load_preset
from pssim.training import TrainingDirError, train

BACKENDS = ["interface", "kernel"]


def small_cfg(episodes=4, runs=2):
    return load_preset("paper").replace(scenario={"N": 12, "steps": 150, "R0": 60.0, "target": (300.0, 300.0)},
                                        training={"episodes": episodes, "runs": runs, "seed": 7,
                                                  "snapshots": [2], "checkpoint_every": 1})


def _H(path):
    return np.array(json.loads(path.read_text())["H"])


@pytest.mark.parametrize("backend", BACKENDS)
def test_same_seed_same_H(tmp_path, backend):
    cfg = small_cfg()
    train(cfg, tmp_path / "a", backend=backend, progress=False)
    train(cfg, tmp_path / "b", backend=backend, progress=False)
    for r in range(2):
        assert np.array_equal(_H(tmp_path / "a" / f"run_{r:03d}" / "policy.json"),
                              _H(tmp_path / "b" / f"run_{r:03d}" / "policy.json"))
    assert not np.array_equal(_H(tmp_path / "a" / "run_000" / "policy.json"),
                              _H(tmp_path / "a" / "run_001" / "policy.json"))
    assert (tmp_path / "a" / "run_000" / "snapshots" / "policy_ep000002.json").exists()
    rows = (tmp_path / "a" / "run_000" / "log.csv").read_text().splitlines()
    assert len(rows) == 5 and rows[0].startswith("episode,mean_reward,entropy,certainty")


def test_kernel_and_interface_backends_agree(tmp_path):
    cfg = small_cfg(episodes=2, runs=1)
    train(cfg, tmp_path / "i", backend="interface", progress=False)
    train(cfg, tmp_path / "k", backend="kernel", progress=False)
    # the reference model (through the World interface) and the fast path: equal to rounding
    # (test_fast_equivalence.py checks the decisions step by step)
    Hi, Hk = _H(tmp_path / "i" / "run_000" / "policy.json"), _H(tmp_path / "k" / "run_000" / "policy.json")
    assert np.allclose(Hi, Hk, rtol=1e-12, atol=0) and not np.allclose(Hk, 1.0)


def test_resume_is_bit_identical(tmp_path):
    full = small_cfg(episodes=5, runs=1)
    train(full, tmp_path / "full", backend="kernel", progress=False)
    # an interrupted run: 3 episodes done, checkpoint written, then a partial log row
    part = small_cfg(episodes=3, runs=1)
    train(part, tmp_path / "part", backend="kernel", progress=False)
    with open(tmp_path / "part" / "run_000" / "log.csv", "a") as fh:
        fh.write("4,garbage-from-a-killed-process\n")
    train(full, tmp_path / "part", backend="kernel", progress=False, resume=True)
    assert np.array_equal(_H(tmp_path / "full" / "run_000" / "policy.json"),
                          _H(tmp_path / "part" / "run_000" / "policy.json"))
    a = (tmp_path / "full" / "run_000" / "log.csv").read_text().splitlines()
    b = (tmp_path / "part" / "run_000" / "log.csv").read_text().splitlines()
    assert [r.split(",")[:5] for r in a] == [r.split(",")[:5] for r in b]


def test_parallel_workers_match_serial(tmp_path):
    cfg = small_cfg(episodes=2, runs=2)
    train(cfg, tmp_path / "s", backend="kernel", progress=False, workers=1)
    train(cfg, tmp_path / "p", backend="kernel", progress=False, workers=2)
    for r in range(2):
        assert np.array_equal(_H(tmp_path / "s" / f"run_{r:03d}" / "policy.json"),
                              _H(tmp_path / "p" / f"run_{r:03d}" / "policy.json"))


def test_existing_folder_protected(tmp_path):
    cfg = small_cfg(episodes=1, runs=1)
    out = tmp_path / "o"
    train(cfg, out, backend="interface", progress=False)
    before = (out / "run_000" / "policy.json").read_text()
    with pytest.raises(TrainingDirError, match="--resume"):
        train(cfg, out, backend="interface", progress=False)
    assert (out / "run_000" / "policy.json").read_text() == before
    other = tmp_path / "mine"
    other.mkdir()
    (other / "thesis.tex").write_text("precious")
    with pytest.raises(TrainingDirError, match="not a pssim training folder"):
        train(cfg, other, backend="interface", progress=False, force=True)
    assert (other / "thesis.tex").read_text() == "precious"
    with pytest.raises(TrainingDirError, match="different"):
        train(cfg.replace(agent={"eta": 0.1}), out, backend="interface", progress=False, resume=True)
    train(cfg, out, backend="interface", progress=False, force=True)


def test_resume_after_a_real_kill(tmp_path):
    """SIGKILL a training process mid-run, resume it, and get the uninterrupted H bit for bit."""
    import signal
    import subprocess
    import sys
    import time

    args = ["train", "--runs", "1", "--episodes", "8", "--n", "12", "--steps", "20000", "--r0", "60",
            "--target", "300", "300", "--seed", "3", "--checkpoint-every", "1", "--snapshots", "4", "--no-progress"]
    full, killed = tmp_path / "full", tmp_path / "killed"
    subprocess.run([sys.executable, "-m", "pssim", *args, "--out", str(full)], check=True, timeout=300,
                   capture_output=True)
    proc = subprocess.Popen([sys.executable, "-m", "pssim", *args, "--out", str(killed)],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    ckpt = killed / "run_000" / "checkpoint.json"
    deadline = time.time() + 120
    while time.time() < deadline:
        try:
            if json.loads(ckpt.read_text())["episodes_done"] >= 2:
                break
        except (FileNotFoundError, ValueError):
            pass
        time.sleep(0.01)
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=30)
    done = json.loads(ckpt.read_text())["episodes_done"]
    assert 2 <= done, done
    if done < 8:  # interrupted as planned (a very fast machine may have finished)
        assert not (killed / "run_000" / "policy.json").exists()
    subprocess.run([sys.executable, "-m", "pssim", *args, "--out", str(killed), "--resume"], check=True,
                   timeout=300, capture_output=True)
    assert np.array_equal(_H(full / "run_000" / "policy.json"), _H(killed / "run_000" / "policy.json"))
    assert np.array_equal(_H(full / "run_000" / "snapshots" / "policy_ep000004.json"),
                          _H(killed / "run_000" / "snapshots" / "policy_ep000004.json"))


def test_dask_scheduler_matches_local_processes(tmp_path):
    cfg = small_cfg(episodes=2, runs=2)
    train(cfg, tmp_path / "local", backend="kernel", progress=False)
    train(cfg, tmp_path / "dask", backend="kernel", progress=False, scheduler="local", workers=2)
    for r in range(2):
        assert np.array_equal(_H(tmp_path / "local" / f"run_{r:03d}" / "policy.json"),
                              _H(tmp_path / "dask" / f"run_{r:03d}" / "policy.json"))


def test_resume_with_fewer_episodes_is_refused(tmp_path):
    """The policy's provenance must not say fewer episodes than its checkpoint and log hold."""
    out = tmp_path / "o"
    train(small_cfg(episodes=4, runs=1), out, backend="kernel", progress=False)
    before = (out / "run_000" / "policy.json").read_text()
    with pytest.raises(TrainingDirError, match="cannot shrink"):
        train(small_cfg(episodes=2, runs=1), out, backend="kernel", progress=False, resume=True)
    assert (out / "run_000" / "policy.json").read_text() == before
    prov = json.loads(before)["provenance"]
    assert prov["episodes"] == 4 == json.loads((out / "run_000" / "checkpoint.json").read_text())["episodes_done"]


def test_resume_config_reads_the_folder(tmp_path):
    from pssim.training import resume_config

    out = tmp_path / "o"
    cfg = small_cfg(episodes=2, runs=1)
    train(cfg, out, backend="kernel", progress=False)
    assert resume_config(out) == cfg
    grown = resume_config(out, [("--episodes 5", "training", "episodes", 5), ("--n 12", "scenario", "N", 12)])
    assert grown.training.episodes == 5 and grown.agent == cfg.agent and grown.scenario == cfg.scenario
    with pytest.raises(TrainingDirError, match=r"--m 9 contradicts .*config.toml \(m = 15\)"):
        resume_config(out, [("--m 9", "agent", "m", 9)])
    with pytest.raises(TrainingDirError, match="--runs 0 is fewer"):
        resume_config(out, [("--runs 0", "training", "runs", 0)])
    with pytest.raises(TrainingDirError, match="nothing to resume"):
        resume_config(tmp_path / "none")


def test_a_job_error_in_a_worker_is_one_line(tmp_path):
    """A bad checkpoint found inside a worker process comes back as the same one-line error."""
    out = tmp_path / "o"
    cfg = small_cfg(episodes=2, runs=2)
    train(cfg, out, backend="kernel", progress=False)
    (out / "run_001" / "checkpoint.json").write_text("{not json")
    with pytest.raises(TrainingDirError, match="unreadable checkpoint") as info:
        train(small_cfg(episodes=3, runs=2), out, backend="kernel", progress=False, resume=True, workers=2)
    assert "\n" not in str(info.value) and info.value.__cause__ is None
