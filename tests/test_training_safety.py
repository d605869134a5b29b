"""Crash-safe training folders (issue 25): one writer per folder, durable writes that fail in
one line and leave no temporary files, a resume that checks the folder against its manifest,
and a write that fails at any point followed by a resume gives the bit-identical H."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time

import numpy as np
import pytest

import pssim.fileio as fileio
from pssim.config import load_preset
from pssim.fileio import LOCK_NAME, WriteError
from pssim.folderlock import FolderBusyError, FolderLock
from pssim.training import TrainingDirError, train


def cfg(episodes=4, runs=1, every=2):
    return load_preset("paper").replace(scenario={"N": 10, "steps": 60, "R0": 40.0, "target": (200.0, 200.0)},
                                        training={"episodes": episodes, "runs": runs, "seed": 3,
                                                  "snapshots": [1], "checkpoint_every": every})


def H_of(out, run=0):
    return np.array(json.loads((out / f"run_{run:03d}" / "policy.json").read_text())["H"])


def test_a_folder_in_use_is_refused_naming_its_holder(tmp_path):
    out = tmp_path / "t"
    train(cfg(), out, progress=False)
    with FolderLock(out, "pssim train --out t"):
        with pytest.raises(FolderBusyError, match=rf"in use by pid {os.getpid()} \(pssim train --out t, since"):
            train(cfg(episodes=6), out, resume=True, progress=False)
    rows = (out / "run_000" / "log.csv").read_text().splitlines()
    assert len(rows) == 1 + 4  # nothing was written by the refused resume
    train(cfg(episodes=6), out, resume=True, progress=False)  # free again once released
    assert len((out / "run_000" / "log.csv").read_text().splitlines()) == 1 + 6


def test_a_lock_left_by_a_killed_process_is_taken_over_and_named(tmp_path, caplog):
    out = tmp_path / "t"
    code = ("import sys, time; from pssim.folderlock import FolderLock; "
            "l = FolderLock(sys.argv[1], 'pssim train').acquire(); print('held', flush=True); time.sleep(60)")
    p = subprocess.Popen([sys.executable, "-c", code, str(out)], stdout=subprocess.PIPE, text=True)
    assert p.stdout.readline().strip() == "held"
    with pytest.raises(FolderBusyError, match=f"pid {p.pid}"):
        FolderLock(out).acquire()
    p.kill()
    p.wait()
    with caplog.at_level("WARNING"):
        lock = FolderLock(out, "pssim train").acquire()
    assert lock.stale is not None and lock.stale["pid"] == p.pid
    assert f"pid {p.pid}" in caplog.text and "no longer running" in caplog.text
    lock.release()


def test_an_edited_config_is_refused_or_accepted_and_recorded(tmp_path):
    out = tmp_path / "t"
    train(cfg(), out, progress=False)
    text = (out / "config.toml").read_text()
    assert "eta = 0.5" in text
    (out / "config.toml").write_text(text.replace("eta = 0.5", "eta = 0.25"))
    with pytest.raises(TrainingDirError, match=r"config.toml was edited since the training began \(agent.eta\)"):
        train(cfg(episodes=6), out, resume=True, progress=False)
    from pssim.training import resume_config

    c2 = resume_config(out, [("--episodes 6", "training", "episodes", 6)], accept_config=True)
    assert c2.agent.eta == 0.25
    train(c2, out, resume=True, progress=False, accept_config=True, command="pssim train --resume")
    man = json.loads((out / "manifest.json").read_text())
    assert man["config"]["agent"]["eta"] == 0.25
    assert man["accepted_config"][0]["keys"] == ["agent.eta"]


def test_resume_keeps_the_manifests_origin(tmp_path):
    out = tmp_path / "t"
    train(cfg(), out, progress=False, command="pssim train --out t")
    first = json.loads((out / "manifest.json").read_text())
    time.sleep(1.1)
    train(cfg(episodes=6), out, resume=True, progress=False, command="pssim train --resume --out t")
    man = json.loads((out / "manifest.json").read_text())
    assert man["command"] == first["command"] == "pssim train --out t"
    assert man["created"] == first["created"]
    assert man["resumed"][0]["command"] == "pssim train --resume --out t"
    assert man["config"]["training"]["episodes"] == 6


@pytest.mark.parametrize("value", ["-5", "1e400", "true", "2.5", '"3"'])
def test_a_corrupt_checkpoint_is_one_line_and_touches_nothing(tmp_path, value):
    out = tmp_path / "t"
    train(cfg(), out, progress=False)
    ck = out / "run_000" / "checkpoint.json"
    data = json.loads(ck.read_text())
    ck.write_text(json.dumps(data).replace(f'"episodes_done": {data["episodes_done"]}', f'"episodes_done": {value}'))
    log_before = (out / "run_000" / "log.csv").read_text()
    with pytest.raises(TrainingDirError, match="checkpoint") as ei:
        train(cfg(episodes=6), out, resume=True, progress=False)
    assert "\n" not in str(ei.value)
    assert (out / "run_000" / "log.csv").read_text() == log_before


def test_a_log_shorter_than_its_checkpoint_is_refused(tmp_path):
    out = tmp_path / "t"
    train(cfg(), out, progress=False)
    log = out / "run_000" / "log.csv"
    lines = log.read_text().splitlines(keepends=True)
    log.write_text("".join(lines[:3]))  # 2 of 4 episodes left
    with pytest.raises(TrainingDirError, match="holds 2 episodes but the checkpoint 4"):
        train(cfg(episodes=6), out, resume=True, progress=False)


def test_a_failed_write_is_one_line_naming_the_file_and_leaves_no_temp_files(tmp_path, monkeypatch):
    def boom(fd):
        raise OSError(28, "No space left on device")
    monkeypatch.setattr(fileio.os, "fsync", boom)
    with pytest.raises(WriteError, match=r"cannot write .*: No space left on device"):
        fileio.atomic_write_text(tmp_path / "a.json", "{}")
    assert list(tmp_path.iterdir()) == []


def test_a_write_failing_at_every_write_point_then_resume_gives_the_same_H(tmp_path, monkeypatch):
    """Every fsync of a training (log rows, probability rows, checkpoints, snapshots, the
    policy, the manifest) fails once in turn; the resumed training ends with the H of an
    uninterrupted one, and no temporary file is left anywhere."""
    ref = tmp_path / "ref"
    train(cfg(), ref, progress=False)
    H_ref = H_of(ref)
    real = os.fsync
    calls = {"n": 0}

    def counting(fd):
        calls["n"] += 1
        return real(fd)
    monkeypatch.setattr(fileio.os, "fsync", counting)
    train(cfg(), tmp_path / "count", progress=False)
    n_points = calls["n"]
    assert n_points >= 10
    for k in range(1, n_points + 1):
        out = tmp_path / f"f{k}"
        calls["n"] = 0

        def failing(fd, k=k):
            calls["n"] += 1
            if calls["n"] == k:
                raise OSError(28, "No space left on device")
            return real(fd)
        monkeypatch.setattr(fileio.os, "fsync", failing)
        with pytest.raises(WriteError):
            train(cfg(), out, progress=False)
        monkeypatch.setattr(fileio.os, "fsync", real)
        if (out / "manifest.json").exists():
            train(cfg(), out, resume=True, progress=False)
        else:  # the very first write failed: nothing to resume, start again
            train(cfg(), out, progress=False, force=True)
        assert np.array_equal(H_of(out), H_ref), k
        assert not [p for p in out.rglob("*") if ".tmp" in p.name], k
        assert (out / LOCK_NAME).read_text() == ""  # released: no holder named
