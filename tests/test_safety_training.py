"""Training with the avoidance layer on (issue 24, item 5): ``pssim train --robot R --safety on``
trains in the robot's point-agent twin (discs with its sensors), in the preset's task scaled to
the robot's metres and seconds, and a resume trains on in that same world."""

from __future__ import annotations

import json

import numpy as np
import pytest

from cli_run import cli
from pssim.config import ConfigError, load_preset
from pssim.policy import Policy
from robots.limits import robot_training_scenario
from robots.spec import load_robot

SMALL = ("--n", "20", "--r0", "50", "--steps", "120", "--runs", "1", "--no-progress")


def test_the_paper_task_is_scaled_to_one_control_period_per_step():
    sc = robot_training_scenario(load_preset("paper").scenario, load_robot("epuck"), 0.1, 0.1)
    assert (sc.R0, sc.target, sc.arrival_radius, sc.v, sc.dt, sc.steps) == (3.0, (30.0, 30.0), 0.2, 0.1, 0.1, 10000)
    assert sc.min_separation == pytest.approx(2.4 * load_robot("epuck").footprint_radius)  # bodies start apart
    moving = load_preset("paper").scenario.__class__(target_velocity=(0.5, 0.0))
    assert robot_training_scenario(moving, load_robot("epuck"), 0.05, 0.2).target_velocity == (0.025, 0.0)


def test_train_with_the_layer_records_its_world_and_resumes_in_it(tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    rc, out, err = cli("train", "--robot", "epuck", "--safety", "on", "--episodes", "2", *SMALL, "--out", str(a))
    assert rc == 0, err
    assert "avoidance layer: on (8 proximity sensors" in out and "R0 0.5 m, target (30, 30) m" in out
    man = json.loads((a / "manifest.json").read_text())
    assert man["world"]["factory"] == "pssim.safety:training_world"
    assert man["config"]["safety"]["enabled"] is True and man["config"]["scenario"]["R0"] == 0.5
    rc, _, err = cli("train", "--resume", "--episodes", "3", "--out", str(a), "--no-progress")
    assert rc == 0, err
    rc, _, err = cli("train", "--robot", "epuck", "--safety", "on", "--episodes", "3", *SMALL, "--out", str(b))
    assert rc == 0, err
    pa, pb = Policy.load(a / "run_000" / "policy.json"), Policy.load(b / "run_000" / "policy.json")
    assert np.array_equal(pa.H, pb.H)  # 2 + 1 episodes resumed in the twin = 3 in one go
    assert pa.provenance["world"]["factory"] == "pssim.safety:training_world"
    assert len((a / "run_000" / "log.csv").read_text().strip().splitlines()) == 4


def test_the_layer_changes_what_is_learned_from_a_dense_start(tmp_path):
    """Same task, same seeds, through the same World interface: with the layer the agents are
    steered apart, so H differs from the twin without it."""
    from pssim.training import train

    rc, _, err = cli("train", "--robot", "epuck", "--safety", "on", "--episodes", "2", *SMALL,
                     "--out", str(tmp_path / "on"))
    assert rc == 0, err
    on = json.loads((tmp_path / "on" / "manifest.json").read_text())
    from pssim.config import Config

    cfg = Config.from_dict(on["config"]).replace(safety={"enabled": False})
    train(cfg, tmp_path / "off", backend="interface", progress=False)
    h_on = Policy.load(tmp_path / "on" / "run_000" / "policy.json").H
    h_off = Policy.load(tmp_path / "off" / "run_000" / "policy.json").H
    assert not np.array_equal(h_on, h_off)


def test_the_layer_needs_a_robot_and_the_kernel_refuses_it(tmp_path):
    rc, out, err = cli("train", "--safety", "on", "--episodes", "1", *SMALL, "--out", str(tmp_path / "x"))
    assert rc == 2 and "--safety on: give it with --robot" in err and "Traceback" not in err
    assert not (tmp_path / "x").exists()
    from pssim.training import kernel_refusal, train

    cfg = load_preset("quick").replace(safety={"enabled": True}, training={"runs": 1, "episodes": 1, "snapshots": []})
    assert "avoidance layer" in kernel_refusal(cfg)
    with pytest.raises(ConfigError, match="avoidance layer"):
        train(cfg, tmp_path / "k", progress=False)
    with pytest.raises(ConfigError, match="sensor geometry"):
        train(cfg, tmp_path / "i", backend="interface", progress=False)


def test_the_size_check_uses_the_twins_rate(tmp_path):
    rc, _, err = cli("train", "--robot", "epuck", "--safety", "on", "--out", str(tmp_path / "p"), "--no-progress")
    assert rc == 2 and "0.02 M agent-steps/s" in err
    assert not (tmp_path / "p").exists()


def test_a_resume_in_another_world_or_a_bad_world_record_is_refused(tmp_path):
    from pssim.training import TrainingDirError, folder_world, train

    a = tmp_path / "a"
    rc, _, err = cli("train", "--robot", "epuck", "--safety", "on", "--episodes", "1", *SMALL, "--out", str(a))
    assert rc == 0, err
    from pssim.config import Config

    cfg = Config.from_dict(json.loads((a / "manifest.json").read_text())["config"]).replace(training={"episodes": 2})
    other = {"factory": "robots.world:training_world", "kwargs": {"robot": "epuck", "physics": None}}
    before = (a / "run_000" / "log.csv").read_text()
    with pytest.raises(TrainingDirError, match="trained in another world"):
        train(cfg, a, resume=True, backend="interface", progress=False, world=other)
    assert (a / "run_000" / "log.csv").read_text() == before
    man = json.loads((a / "manifest.json").read_text())
    man["world"] = "pssim.safety:training_world"
    (a / "manifest.json").write_text(json.dumps(man))
    with pytest.raises(TrainingDirError, match="'world' must be a table"):
        folder_world(a)
