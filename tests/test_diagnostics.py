"""Learning diagnostics: visits before / after arrival, counterfactual rewards, the probability log."""
import json
import subprocess
import sys

import numpy as np
import pytest

from pssim.config import load_preset
from pssim.diagnostics import (arrival_times, counterfactual_rewards, format_diagnostics, traced_rollout,
                               visit_diagnostics)
from pssim.episode import evaluate_episode, rollout_seeds
from pssim.kinematic import KinematicWorld
from pssim.model import StreamRandom, run_episode
from pssim.model.learning import rewards
from pssim.policy import Policy, target_seeking_H
from pssim.rollout import rollout
from pssim.run_files import PROB_FILE, probability_fields
from pssim.training import train


def small(steps=400, **scenario):
    sc = {"N": 12, "steps": steps, "R0": 40.0, "target": (150.0, 150.0), "arrival_radius": 20.0, **scenario}
    return load_preset("paper").replace(scenario=sc)


@pytest.fixture
def seeker():
    return Policy(target_seeking_H())


def test_visits_before_and_after_add_up_to_the_rollouts_state_counts(seeker):
    cfg = small()
    d = visit_diagnostics(seeker, cfg.scenario, cfg.agent, [0, 1])
    before = np.array([r["visits"]["before"] for r in d["states"]])
    after = np.array([r["visits"]["after"] for r in d["states"]])
    counts = sum(evaluate_episode(seeker.H, cfg.agent, cfg.scenario, rollout_seeds(s)).state_counts for s in (0, 1))
    assert np.array_equal(before + after, counts)
    assert before.sum() > 0 and after.sum() > 0  # the case exercises both phases
    # the split at each agent's own arrival: agent i has steps - arrival_i visits after it
    # (the arrival steps of pssim.rollout, an independent measurement)
    expect = 0
    for s in (0, 1):
        arr = rollout(KinematicWorld(cfg.scenario), seeker, seed=s).arrival_step
        assert (arr >= 0).any()
        expect += int(np.sum(np.where(arr >= 0, cfg.scenario.steps - arr, 0)))
    assert after.sum() == expect
    assert d["after_fraction"] == pytest.approx(expect / (2 * 12 * cfg.scenario.steps))
    text = format_diagnostics(d)
    assert "neighbours right / target left" in text and "reward spread" in text


def test_arrival_times_are_the_rollouts(seeker):
    cfg = small(target_velocity=(0.3, -0.2))  # a moving target: arrival against target_at(t)
    tr = traced_rollout(seeker.H, cfg.agent, cfg.scenario, 3)
    arr = arrival_times(tr["positions"], tr["targets"], cfg.scenario.arrival_radius)
    ref = rollout(KinematicWorld(cfg.scenario), seeker, seed=3).arrival_step
    assert np.array_equal(np.where(arr > cfg.scenario.steps, -1, arr), ref) and (ref >= 0).any()


def test_agents_that_start_inside_the_radius_have_every_visit_after(seeker):
    cfg = small(steps=200, target=(0.0, 0.0), arrival_radius=500.0)
    d = visit_diagnostics(seeker, cfg.scenario, cfg.agent, [0])
    assert sum(r["visits"]["before"] for r in d["states"]) == 0
    assert sum(r["visits"]["after"] for r in d["states"]) == 12 * 200
    assert d["after_fraction"] == 1.0 and d["mean_arrival_step"] == 0.0
    far = small(steps=200, target=(5000.0, 0.0))
    d = visit_diagnostics(seeker, far.scenario, far.agent, [0])
    assert sum(r["visits"]["after"] for r in d["states"]) == 0 and d["arrived_fraction"] == 0.0
    assert all(r["reward"]["after"] == {"samples": 0} for r in d["states"])


@pytest.mark.parametrize("distance,cosine,velocity", [("scaled", "before", (0.0, 0.0)), ("scaled", "after", (0.0, 0.0)),
                                                      ("sign", "after", (0.4, -0.3)), ("sign", "before", (0.4, -0.3))])
def test_counterfactual_reward_of_the_action_taken_is_the_reference_models_reward(distance, cosine, velocity):
    """The reference model learns along its own trajectory (H changes every step); the
    counterfactual reward of each step's action, summed, is the reward it accumulated."""
    cfg = small(steps=300, target_velocity=velocity).replace(
        agent={"distance_reward": distance, "cosine_heading": cosine})
    sc, ag = cfg.scenario, cfg.agent
    seeds = rollout_seeds(5)
    H = np.ones((9, ag.m))
    rec = run_episode(KinematicWorld(sc), H, ag, StreamRandom(seeds, sc.N, ag.sigma_rad), learn=True, trace=True)
    from pssim.model import initial_state
    pos0, head0 = initial_state(sc, np.random.default_rng(seeds[0]))
    X = np.concatenate([pos0[None], rec.trace["positions"]])
    Hd = np.concatenate([head0[None], rec.trace["headings"]])
    A = rec.trace["actions"]
    tg = np.array([[sc.target[0] + sc.target_velocity[0] * sc.dt * t, sc.target[1] + sc.target_velocity[1] * sc.dt * t]
                   for t in range(sc.steps + 1)])
    taken = np.empty((sc.steps, sc.N))
    spread = 0.0
    for t in range(sc.steps):
        R = counterfactual_rewards(X[t], Hd[t], np.repeat(tg[t][None], sc.N, axis=0), ag, sc)
        assert R.shape == (sc.N, ag.m)
        taken[t] = R[np.arange(sc.N), A[t]]
        spread = max(spread, float(np.ptp(R, axis=1).max()))
        ref = rewards(X[t], tg[t], X[t + 1], Hd[t + 1], tg[t + 1], ag.w_d, ag.w_o, sc.v * sc.dt,
                      distance=distance, cosine=cosine, prev_headings=Hd[t])
        np.testing.assert_allclose(taken[t], ref, rtol=0, atol=1e-9)
    assert taken.sum() / (sc.N * sc.steps) == pytest.approx(rec.mean_reward, rel=1e-9, abs=1e-12)
    # the actions do differ in reward (the check above would not notice a reward that ignores the action)
    assert spread > 0.1


def test_counterfactual_rewards_on_constructed_visits():
    """Far from the target the distance term of a turn is about cos(angle to the target after the turn)."""
    cfg = small()
    ag, sc = cfg.agent, cfg.scenario  # cosine "before": the cosine term is the same for every action
    pos = np.array([[0.0, 0.0], [0.0, 0.0]])
    head = np.array([[1.0, 0.0], [1.0, 0.0]])
    tgt = np.array([[1e6, 0.0], [0.0, -1e6]])  # straight ahead; 90 deg to the right
    R = counterfactual_rewards(pos, head, tgt, ag, sc)
    turns = np.radians(np.arange(15) - 7) * 5
    np.testing.assert_allclose(R[0], 0.5 * np.cos(turns) + 0.5, atol=1e-5)
    np.testing.assert_allclose(R[1], 0.5 * np.cos(turns + np.pi / 2) + 0.0, atol=1e-5)
    assert R[0].argmax() == 7 and R[1].argmax() == 0 and R[1].argmin() == 14
    assert np.ptp(R[0]) == pytest.approx(0.5 * (1 - np.cos(np.radians(35))), abs=1e-5)


def test_reward_spread_per_state(seeker):
    cfg = small(steps=300)
    d = visit_diagnostics(seeker, cfg.scenario, cfg.agent, [0], sample=200)
    seen = 0
    for r in d["states"]:
        for ph in ("before", "after"):
            q = r["reward"][ph]
            assert q["samples"] <= 200 and q["samples"] == min(200, r["visits"][ph])
            if q["samples"]:
                seen += 1
                assert q["worst_mean"] <= min(q["mean_by_action"]) + 1e-12
                assert q["best_mean"] >= max(q["mean_by_action"]) - 1e-12
                assert q["gap_mean"] == pytest.approx(q["best_mean"] - q["worst_mean"])
                assert 0 < q["best_action_share"] <= 1 and 0 <= q["all_positive_share"] <= 1
    assert seen >= 6
    # target on the left, neighbours left: the best turn is to the left before arrival
    q = d["states"][8]["reward"]["before"]
    assert q["samples"] and q["best_turn_deg"] > 0


def small_train(episodes, every=1):
    return load_preset("paper").replace(scenario={"N": 12, "steps": 150, "R0": 60.0, "target": (300.0, 300.0)},
                                        training={"episodes": episodes, "runs": 1, "seed": 7, "snapshots": [2],
                                                  "checkpoint_every": every})


def _rows(path):
    lines = path.read_text().splitlines()
    return lines[0].split(","), np.array([[float(x) for x in ln.split(",")] for ln in lines[1:]])


def test_probability_log_matches_the_policy_files(tmp_path):
    out = tmp_path / "t"
    train(small_train(4), out, backend="kernel", progress=False)
    header, rows = _rows(out / "run_000" / PROB_FILE)
    assert header == probability_fields(15) and rows.shape == (4, 1 + 9 * 15)
    assert np.array_equal(rows[:, 0], [1, 2, 3, 4])
    final = Policy.load(out / "run_000" / "policy.json").probabilities()
    np.testing.assert_allclose(rows[-1, 1:].reshape(9, 15), final, rtol=1e-5, atol=1e-12)
    snap = Policy.load(out / "run_000" / "snapshots" / "policy_ep000002.json").probabilities()
    np.testing.assert_allclose(rows[1, 1:].reshape(9, 15), snap, rtol=1e-5, atol=1e-12)
    assert not np.allclose(rows[0, 1:], rows[-1, 1:])  # it learns: the rows change


def test_probability_log_survives_resume(tmp_path):
    train(small_train(5, every=2), tmp_path / "full", backend="kernel", progress=False)
    part = tmp_path / "part"
    train(small_train(3, every=2), part, backend="kernel", progress=False)
    # a killed process: a complete row past the last checkpoint (3) and a half-written one
    with open(part / "run_000" / PROB_FILE, "a") as fh:
        fh.write("4," + ",".join(["0.5"] * 135) + "\n5,0.1,0.")
    train(small_train(5, every=2), part, backend="kernel", progress=False, resume=True)
    a = (tmp_path / "full" / "run_000" / PROB_FILE).read_bytes()
    b = (part / "run_000" / PROB_FILE).read_bytes()
    assert a == b and len(a.splitlines()) == 6


@pytest.mark.slow  # a second real kill -9 (tests/test_training.py has one); the injected-row resume test stays
def test_probability_log_after_a_real_kill(tmp_path):
    """SIGKILL a training mid-run and resume it: probabilities.csv is the uninterrupted run's, byte for byte."""
    import signal
    import time

    args = ["train", "--runs", "1", "--episodes", "8", "--n", "12", "--steps", "20000", "--r0", "60",
            "--target", "300", "300", "--seed", "3", "--checkpoint-every", "2", "--snapshots", "4", "--no-progress"]
    full, killed = tmp_path / "full", tmp_path / "killed"
    subprocess.run([sys.executable, "-m", "pssim", *args, "--out", str(full)], check=True, timeout=300,
                   capture_output=True)
    proc = subprocess.Popen([sys.executable, "-m", "pssim", *args, "--out", str(killed)],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    log = killed / "run_000" / PROB_FILE
    deadline = time.time() + 120
    while time.time() < deadline:  # kill after episode 3 is logged: past the checkpoint of episode 2
        try:
            if len(log.read_text().splitlines()) >= 4:
                break
        except FileNotFoundError:
            pass
        time.sleep(0.005)
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=30)
    subprocess.run([sys.executable, "-m", "pssim", *args, "--out", str(killed), "--resume"], check=True,
                   timeout=300, capture_output=True)
    assert (full / "run_000" / PROB_FILE).read_bytes() == log.read_bytes()
    assert (killed / "probabilities.png").stat().st_size > 1000


def test_probabilities_figure(tmp_path):
    from evaluation.figures import plot_probabilities, probabilities_figure, read_probabilities

    out = tmp_path / "t"
    train(small_train(3).replace(training={"runs": 2}), out, backend="kernel", progress=False)
    paths = sorted(out.glob("run_*/" + PROB_FILE))
    eps, P, m = read_probabilities(paths)
    assert list(eps) == [1, 2, 3] and P.shape == (2, 3, 9, 15) and m == 15
    np.testing.assert_allclose(P.sum(axis=3), 1.0, atol=1e-4)
    fig = probabilities_figure(paths, dtheta_deg=5.0)
    assert len([ax for ax in fig.axes if ax.get_title()]) == 9
    import matplotlib.pyplot as plt
    plt.close(fig)
    assert plot_probabilities(paths, tmp_path / "p.png").stat().st_size > 1000


def test_train_command_writes_the_probability_figure(tmp_path):
    from pssim.cli import main

    out = tmp_path / "tr"
    assert main(["train", "--runs", "1", "--episodes", "2", "--n", "10", "--steps", "50", "--out", str(out),
                 "--no-progress", "--json"]) == 0
    assert (out / "training.png").exists() and (out / "probabilities.png").stat().st_size > 1000
    assert len((out / "run_000" / PROB_FILE).read_text().splitlines()) == 3


def _pssim(*args):
    return subprocess.run([sys.executable, "-m", "pssim", *args], capture_output=True, text=True, timeout=300)


def test_inspect_diagnostics_cli(tmp_path):
    proc = _pssim("inspect", "--diagnostics", "--seeds", "1", "--steps", "300", "--json")
    assert proc.returncode == 0, proc.stderr
    info = json.loads(proc.stdout)
    d = info["diagnostics"]
    assert d["preset"] == "paper" and d["N"] == 50 and d["steps"] == 300 and len(d["states"]) == 9
    assert sum(r["visits"]["before"] + r["visits"]["after"] for r in d["states"]) == 50 * 300
    text = _pssim("inspect", "--diagnostics", "--seeds", "1", "--steps", "300").stdout
    assert "visits per state" in text and "reward spread between actions" in text and "decision rules" in text
    plain = _pssim("inspect", "--json")
    assert plain.returncode == 0 and "diagnostics" not in json.loads(plain.stdout)
    bad = _pssim("inspect", "--seeds", "3")
    assert bad.returncode == 2 and "--diagnostics" in bad.stderr and "Traceback" not in bad.stderr
