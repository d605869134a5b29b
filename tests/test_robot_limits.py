"""Training within a robot's limits (issue 11, item 6a): the largest commanded turn is the robot's
largest feasible turn per period, so such a policy never saturates the wheels at that speed."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from pssim.cli import main
from pssim.config import load_preset
from pssim.model import action_turns_deg
from pssim.policy import Policy
from pssim.rollout import rollout
from robots.errors import RobotError
from robots.limits import MARGIN_DEG, feasible_turn_deg, limit_agent
from robots.spec import load_robot
from robots.world import PyBulletWorld, robot_scenario


@pytest.fixture(scope="module")
def epuck():
    return load_robot("epuck")


def test_the_feasible_turn_is_the_wheel_limit_formula(epuck):
    v, T = 0.1, 0.1
    expect = math.degrees(2 * (epuck.max_wheel_speed * min(epuck.wheel_radii) - v) / epuck.effective_track_m * T)
    assert feasible_turn_deg(epuck, v, T) == pytest.approx(expect)
    assert feasible_turn_deg(epuck, 0.05, T) > feasible_turn_deg(epuck, 0.1, T)  # slower turns tighter
    with pytest.raises(RobotError, match="cannot drive"):
        feasible_turn_deg(epuck, 1.0, T)
    with pytest.raises(RobotError, match="period"):
        feasible_turn_deg(epuck, 0.1, 0.0)


def test_limit_agent_scales_dtheta_only_when_the_policy_turns_too_far(epuck):
    cfg = load_preset("paper")
    limited, info = limit_agent(cfg, epuck, 0.1, 0.1)
    assert info["limited"] and limited.agent.m == cfg.agent.m
    theta_max = limited.agent.dtheta_deg * (limited.agent.m - 1) / 2
    assert theta_max == pytest.approx(info["feasible_turn_deg"] - MARGIN_DEG)
    gentle = cfg.replace(agent={"dtheta_deg": 0.1})
    same, info = limit_agent(gentle, epuck, 0.1, 0.1)
    assert not info["limited"] and same.agent.dtheta_deg == 0.1


def test_a_limit_aware_training_never_commands_an_infeasible_turn(tmp_path, epuck):
    out = tmp_path / "t"
    assert main(["train", "--preset", "quick", "--robot", "epuck", "--runs", "1", "--episodes", "2",
                 "--out", str(out), "--no-progress"]) == 0
    limits = json.loads((out / "robot_limits.json").read_text())
    pol = Policy.load(out / "run_000" / "policy.json")
    turns = action_turns_deg(pol.m, pol.dtheta_deg)
    assert np.abs(turns).max() <= limits["feasible_turn_deg"]
    # driven in PyBullet at the speed it was limited for: no command saturates a wheel
    sc = robot_scenario(epuck, n=10, steps=40)
    assert sc.v == pytest.approx(limits["speed_m_s"]) and sc.dt == pytest.approx(limits["period_s"])
    with PyBulletWorld(sc, "epuck") as w:
        rollout(w, pol, 40, 0)
        s = w.physics_summary()
    assert s["periods"] == 40 and s["saturated_fraction"] == 0.0
    # the paper-scale policy in the same world does saturate: the check can fail
    wide = Policy(np.ones((9, 15)), dtheta_deg=5.0)
    with PyBulletWorld(sc, "epuck") as w:
        rollout(w, wide, 40, 0)
        assert w.physics_summary()["saturated_fraction"] > 0


def test_robot_options_fail_in_one_line(tmp_path, capsys):
    rc = main(["train", "--preset", "quick", "--robot", "epuck", "--speed", "0.5", "--runs", "1",
               "--episodes", "1", "--out", str(tmp_path / "x"), "--no-progress"])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and "cannot drive" in err[0]
    rc = main(["train", "--preset", "quick", "--robot", "nosuchbot", "--runs", "1", "--episodes", "1",
               "--out", str(tmp_path / "y"), "--no-progress"])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and "unknown robot" in err[0]


# -- learning inside PyBullet from a given H (issue 11, item 6b) ------------------------------------
def test_a_training_continues_from_the_given_h_exactly(tmp_path):
    from pssim.episode import episode_seeds, train_episode
    from pssim.training import train

    cfg = load_preset("quick").replace(training={"runs": 1, "episodes": 1, "snapshots": [], "checkpoint_every": 1})
    start = Policy(1.0 + np.arange(9 * cfg.agent.m, dtype=float).reshape(9, cfg.agent.m) % 7,
                   k=cfg.agent.k, dtheta_deg=cfg.agent.dtheta_deg, theta_th_deg=cfg.agent.theta_th_deg)
    train(cfg, tmp_path / "t", progress=False, init={"H": start.H.tolist(), "source": "test"})
    H = start.H.copy()
    train_episode(H, cfg.agent, cfg.scenario, episode_seeds(cfg.training.seed, 0, 0))
    got = Policy.load(tmp_path / "t" / "run_000" / "policy.json")
    assert np.array_equal(got.H, H)
    assert got.provenance["init"] == "test"


def test_pybullet_learning_runs_checkpoints_and_records_its_world(tmp_path, capsys):
    init = tmp_path / "init.json"
    Policy(np.ones((9, 15)) + np.eye(9, 15) * 5, dtheta_deg=0.8).save(init)
    out = tmp_path / "pb"
    assert main(["train", "--world", "pybullet", "--robot", "epuck", "--init", str(init), "--episodes", "2",
                 "--steps", "30", "--out", str(out), "--no-progress"]) == 0
    log = (out / "run_000" / "log.csv").read_text().strip().splitlines()
    assert len(log) == 3
    assert json.loads((out / "run_000" / "checkpoint.json").read_text())["episodes_done"] == 2
    pol = Policy.load(out / "run_000" / "policy.json")
    assert pol.dtheta_deg == 0.8 and pol.provenance["init"] == str(init)
    assert pol.provenance["world"]["factory"] == "robots.world:training_world"
    assert pol.provenance["config"]["scenario"]["v"] == pytest.approx(0.1)  # metres per second: the robot's task
    assert not np.array_equal(pol.H, Policy.load(init).H)  # it learned
    # resuming: --world pybullet --resume names the command that works, which continues in PyBullet
    capsys.readouterr()
    assert main(["train", "--world", "pybullet", "--resume", "--out", str(out), "--no-progress"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "pssim train --resume --out DIR" in err
    assert main(["train", "--resume", "--out", str(out), "--episodes", "3", "--no-progress"]) == 0
    assert len((out / "run_000" / "log.csv").read_text().strip().splitlines()) == 4
    assert Policy.load(out / "run_000" / "policy.json").provenance["world"]["factory"] == "robots.world:training_world"


def test_a_bad_world_factory_is_one_line(tmp_path):
    from pssim.config import ConfigError
    from pssim.training import train

    cfg = load_preset("quick").replace(training={"runs": 1, "episodes": 1, "snapshots": []})
    with pytest.raises(ConfigError, match="cannot be loaded"):
        train(cfg, tmp_path / "t", backend="interface", progress=False, world={"factory": "robots.world:nothing"})
    assert not (tmp_path / "t").exists()
    with pytest.raises(ConfigError, match="module:function"):
        train(cfg, tmp_path / "u", backend="interface", progress=False, world={"factory": "robots.world"})


def test_inspect_diff_names_the_rules_that_changed(tmp_path, capsys):
    from pssim.interpret import policy_diff
    from pssim.policy import load_policy

    pol = load_policy(None)
    same = policy_diff(pol, pol)
    assert not any(r["changed_rule"] for r in same["states"]) and all(r["total_variation"] == 0 for r in same["states"])
    mirror = Policy(pol.H[:, ::-1].copy(), k=pol.k, dtheta_deg=pol.dtheta_deg, theta_th_deg=pol.theta_th_deg)
    d = policy_diff(pol, mirror)
    t6 = d["states"][6]["turn_deg"]  # state 6's most likely turn, mirrored
    assert d["states"][6]["changed_rule"] and t6[0] < 0 and t6[1] == pytest.approx(-t6[0])
    coarse = Policy(np.ones((9, 5)), dtheta_deg=1.0)
    assert policy_diff(pol, coarse)["states"][0]["total_variation"] is None  # different action sets: turns only
    p = tmp_path / "m.json"
    mirror.save(p)
    assert main(["inspect", "--diff", str(p)]) == 0
    assert "->" in capsys.readouterr().out
