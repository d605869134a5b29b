"""Perception models (issue 11, item 1; docs/model.md, section 16): who is in range, which
neighbour a planted packet-loss draw drops, the delay in periods, the noise statistics, the
same seed giving the same perturbed run, and ``global`` staying bit for bit today's."""

import math
import re
import subprocess
import sys

import numpy as np
import pytest

from pssim.baselines.vicsek import VicsekController
from pssim.config import Config, ConfigError, PerceptionConfig, ScenarioConfig
from pssim.kinematic import KinematicWorld
from pssim.perception import Perception, decide_from_percept, make_perception, perception_seed, sense
from pssim.policy import load_policy
from pssim.rollout import PSController, rollout
from pssim.world import Observation

TH = math.radians(10.0)
EAST, NORTH, WEST, SOUTH = (1.0, 0.0), (0.0, 1.0), (-1.0, 0.0), (0.0, -1.0)


def _line(xs, heads):
    return np.array([[x, 0.0] for x in xs]), np.array(heads, dtype=float)


def test_range_bearing_hears_only_neighbours_in_range():
    # agents at x = 0, 1, 2, 5, 9; k = 3, range 2.5: agent 0 hears 1 and 2 (not 3, 5 away, though it
    # is among its 3 nearest), agent 3 hears nobody (its nearest is 3 away), agent 2 hears 0 and 1
    p, h = _line([0, 1, 2, 5, 9], [EAST, NORTH, SOUTH, WEST, EAST])
    pc = sense(p, h, np.array([100.0, 0.0]), 3, model="range_bearing", range_m=2.5)
    assert pc.n_heard.tolist() == [2, 2, 2, 0, 0]
    np.testing.assert_array_equal(pc.neighbour[0], np.add(NORTH, SOUTH))
    np.testing.assert_array_equal(pc.neighbour[1], np.add(EAST, SOUTH))
    np.testing.assert_array_equal(pc.neighbour[3], [0.0, 0.0])
    # the range is inclusive: at 3.0 agent 3 hears agent 2 (3 away) and nothing else
    pc = sense(p, h, np.array([100.0, 0.0]), 3, model="range_bearing", range_m=3.0)
    assert pc.n_heard[3] == 1
    np.testing.assert_array_equal(pc.neighbour[3], SOUTH)
    # global: the 3 nearest whatever their distance
    pc = sense(p, h, np.array([100.0, 0.0]), 3)
    assert pc.n_heard.tolist() == [3, 3, 3, 3, 3]


def test_nobody_in_range_is_the_aligned_neighbour_bin():
    p, h = _line([0, 10, 20], [NORTH, EAST, EAST])
    pc = sense(p, h, np.array([0.0, 100.0]), 1, model="range_bearing", range_m=1.0)
    assert pc.n_heard.tolist() == [0, 0, 0]
    H = np.ones((9, 3))
    _, states, _ = decide_from_percept(pc, H, np.array([-0.1, 0.0, 0.1]), TH, np.zeros(3), None)
    # neighbour bin 1 (aligned); target due north: agent 0 aligned, agents 1 and 2 (heading east) left
    assert states.tolist() == [3 * 1 + 1, 3 * 1 + 2, 3 * 1 + 2]
    # with one heard neighbour heading east, agent 0 (heading north) perceives it to its right
    pc = sense(p, h, np.array([0.0, 100.0]), 1, model="range_bearing", range_m=10.0)
    _, states, _ = decide_from_percept(pc, H, np.array([-0.1, 0.0, 0.1]), TH, np.zeros(3), None)
    assert states[0] == 3 * 0 + 1


def test_a_planted_packet_loss_draw_drops_that_neighbour_only():
    p, h = _line([0, 1, 2, 3], [EAST, NORTH, SOUTH, WEST])
    loss = np.ones((4, 2))
    loss[0, 1] = 0.05  # agent 0's second slot (agent 2, ascending index) is lost at p = 0.1
    pc = sense(p, h, np.array([9.0, 9.0]), 2, model="range_bearing", range_m=10.0, loss_u=loss, packet_loss=0.1)
    np.testing.assert_array_equal(pc.neighbour[0], NORTH)
    assert pc.n_heard.tolist() == [1, 2, 2, 2]
    # the same draw above the loss level keeps it: the comparison is u < packet_loss
    pc = sense(p, h, np.array([9.0, 9.0]), 2, model="range_bearing", range_m=10.0, loss_u=loss, packet_loss=0.05)
    assert pc.n_heard.tolist() == [2, 2, 2, 2]


def _obs(n=6, seed=0, t=0):
    rng = np.random.default_rng(seed)
    p = rng.uniform(-3, 3, (n, 2))
    a = rng.uniform(-np.pi, np.pi, n)
    return Observation(t, p, np.column_stack([np.cos(a), np.sin(a)]), np.ones(n), np.array([10.0, 0.0]))


def _angle(a, b):
    """Signed angle from vectors a to b (rows)."""
    return np.arctan2(a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0], np.sum(a * b, axis=1))


def test_bearing_and_target_noise_have_the_stated_spread():
    """One neighbour each (k = 1, in range): the perceived heading's angle from the true one is
    N(0, bearing_noise) per step; the target direction's, N(0, target_bearing_noise)."""
    obs = _obs()
    cfg = PerceptionConfig(model="range_bearing", range_m=100.0, bearing_noise_deg=8.0, target_bearing_noise_deg=3.0)
    per = Perception(cfg, 1)
    per.reset(np.random.SeedSequence(5), obs)
    exact = sense(obs.positions, obs.headings, obs.target, 1)
    db, dt = [], []
    for _ in range(3000):
        pc = per.observe(obs)
        db.append(_angle(exact.neighbour, pc.neighbour))
        dt.append(_angle(exact.target, pc.target))
    db, dt = np.degrees(np.concatenate(db)), np.degrees(np.concatenate(dt))
    assert abs(db.mean()) < 0.2 and abs(db.std() - 8.0) < 0.2
    assert abs(dt.mean()) < 0.1 and abs(dt.std() - 3.0) < 0.1
    # the perceived heading keeps its length (a rotation), the noise does not shrink it
    np.testing.assert_allclose(np.hypot(*pc.neighbour.T), 1.0, rtol=1e-12)


def test_packet_loss_rate_is_the_stated_probability():
    obs = _obs(n=10)
    per = Perception(PerceptionConfig(model="range_bearing", range_m=100.0, packet_loss=0.3), 4)
    per.reset(np.random.SeedSequence(1), obs)
    heard = np.array([per.observe(obs).n_heard for _ in range(2000)])
    assert abs(1 - heard.mean() / 4 - 0.3) < 0.01


def test_latency_delays_the_percept_by_whole_periods():
    sc = ScenarioConfig(N=8, R0=5.0, target=(50.0, 0.0), steps=20)
    per = Perception(PerceptionConfig(latency_steps=3), 2)
    w = KinematicWorld(sc, perception=per)
    obs = w.reset(0)
    truth = [obs]
    seen = [obs.percept]
    rng = np.random.default_rng(0)
    for _ in range(10):
        w.apply_turns(rng.uniform(-0.5, 0.5, 8))
        obs = w.step()
        truth.append(obs)
        seen.append(obs.percept)
    for t, pc in enumerate(seen):
        lag = max(0, t - 3)
        assert pc.t == lag
        np.testing.assert_array_equal(pc.heading, truth[lag].headings)
        np.testing.assert_array_equal(pc.target, truth[lag].target[None, :] - truth[lag].positions)
    # the turns it decides are those of the old state (and so differ from the current state's)
    pol = load_policy()
    ctrl = PSController(pol)
    per8 = Perception(PerceptionConfig(latency_steps=3), pol.k)
    sc = ScenarioConfig(N=12, R0=5.0, target=(50.0, 0.0), steps=20)
    w = KinematicWorld(sc, perception=per8)
    obs = w.reset(1)
    for _ in range(6):
        w.apply_turns(np.full(12, 0.6))
        obs = w.step()
    _, st_lag, _ = ctrl.decide(obs, np.random.default_rng(0), None)
    plain = Observation(obs.t, obs.positions, obs.headings, obs.speeds, obs.target)
    _, st_now, _ = ctrl.decide(plain, np.random.default_rng(0), None)
    assert not np.array_equal(st_lag, st_now)


def _run(perception=None, seed=4, sigma=0.0, steps=600, n=30, ctrl=None):
    pol = load_policy()
    sc = ScenarioConfig(N=n, R0=100.0, target=(1200.0, 1200.0), steps=steps)
    return rollout(KinematicWorld(sc, perception=perception), ctrl or pol, steps, seed, sigma_deg=sigma)


RB = PerceptionConfig(model="range_bearing", range_m=60.0, bearing_noise_deg=15.0, packet_loss=0.3,
                      latency_steps=1, target_bearing_noise_deg=5.0)


def test_the_same_seed_gives_the_same_perturbed_run():
    k = load_policy().k
    a = _run(Perception(RB, k), sigma=3.0)
    b = _run(Perception(RB, k), sigma=3.0)
    np.testing.assert_array_equal(a.polarization, b.polarization)
    np.testing.assert_array_equal(a.state_counts, b.state_counts)
    c = _run(Perception(RB, k), sigma=3.0, seed=5)
    assert not np.array_equal(a.polarization, c.polarization)
    d = _run(None, sigma=3.0)  # and the perturbation changes the run
    assert not np.array_equal(a.polarization, d.polarization)


def test_the_perception_stream_is_its_own():
    ss = np.random.SeedSequence(7).spawn(3)[0]
    child = perception_seed(ss)
    assert child.spawn_key == ss.spawn_key + (child.spawn_key[-1],)
    # independent of how often the reset seed was spawned from, and not the world's own stream
    ss.spawn(2)
    assert perception_seed(ss).generate_state(4).tolist() == child.generate_state(4).tolist()
    assert ss.generate_state(4).tolist() != child.generate_state(4).tolist()


def test_global_is_bit_identical_and_its_percept_path_agrees():
    # the default config attaches nothing: the world and the rollout are today's
    assert make_perception(PerceptionConfig(), 7) is None
    assert make_perception(Config().perception, 7) is None
    base = _run(None, sigma=4.0)
    # forcing the percept path with the exact global model decides exactly as the fast path,
    # with the action and sensory-noise streams unshifted
    forced = _run(Perception(PerceptionConfig(), load_policy().k), sigma=4.0)
    np.testing.assert_array_equal(base.polarization, forced.polarization)
    np.testing.assert_array_equal(base.state_counts, forced.state_counts)
    np.testing.assert_array_equal(base.action_counts, forced.action_counts)
    # a range longer than the whole group hears exactly the global neighbours
    far = _run(Perception(PerceptionConfig(model="range_bearing", range_m=1e9), load_policy().k), sigma=4.0)
    np.testing.assert_array_equal(base.polarization, far.polarization)
    # and a short range does not
    near = _run(Perception(PerceptionConfig(model="range_bearing", range_m=15.0), load_policy().k), sigma=4.0)
    assert not np.array_equal(base.polarization, near.polarization)


def test_vicsek_decides_from_the_percept():
    p, h = _line([0, 1, 2], [NORTH, EAST, EAST])
    obs = Observation(0, p, h, np.ones(3), np.array([0.0, 100.0]))
    ctrl = VicsekController(w=0.5, k=1, noise_width_deg=0.0)
    plain, _, _ = ctrl.decide(obs, np.random.default_rng(0), None)
    per = Perception(PerceptionConfig(model="range_bearing", range_m=0.5), 1)
    per.reset(np.random.SeedSequence(0), obs)
    turns, _, _ = ctrl.decide(per.attach(obs), np.random.default_rng(0), None)
    # agent 0 (heading north, target north) hears nobody: its neighbour direction is its own
    # heading, so it goes straight; with global perception it turns towards agent 1's east
    assert turns[0] == pytest.approx(0.0, abs=1e-12)
    assert plain[0] < -0.1
    with pytest.raises(ValueError, match="k = 1 neighbours, the controller uses k = 2"):
        VicsekController(k=2, noise_width_deg=0.0).decide(per.attach(obs), np.random.default_rng(0), None)


def test_bad_perception_levels_are_one_line_errors():
    for data, field in [({"model": "radar"}, "perception.model"), ({"model": "range_bearing"}, "perception.range_m"),
                        ({"model": "range_bearing", "range_m": 1.0, "packet_loss": 1.2}, "perception.packet_loss"),
                        ({"model": "range_bearing", "range_m": 1.0, "bearing_noise_deg": -1.0},
                         "perception.bearing_noise_deg"),
                        ({"latency_steps": -1}, "perception.latency_steps"),
                        ({"latency_steps": 1.5}, "latency_steps"),
                        ({"packet_loss": 0.2}, "perception.packet_loss"),
                        # a non-finite number is refused by the section reader first, naming the section
                        ({"target_bearing_noise_deg": float("nan")},
                         "[perception]: target_bearing_noise_deg must be a finite number")]:
        with pytest.raises(ConfigError, match=re.escape(field)) as exc:
            Config.from_dict({"perception": data})
        assert "\n" not in str(exc.value)
    # a range shorter than the start spacing
    with pytest.raises(ConfigError, match=r"perception\.range_m = 0\.05 is shorter than the start spacing"):
        Config.from_dict({"scenario": {"N": 10, "R0": 1.0, "min_separation": 0.1},
                          "perception": {"model": "range_bearing", "range_m": 0.05}})


def test_cli_refuses_a_bad_perception_section_with_one_line(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text('[perception]\nmodel = "range_bearing"\nrange_m = 50.0\npacket_loss = 1.5\n')
    r = subprocess.run([sys.executable, "-m", "pssim", "evaluate", "--preset", str(bad), "--seeds", "1",
                        "--steps", "10", "--out", str(tmp_path / "out"), "--no-progress"],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 2
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and "perception.packet_loss" in lines[0], r.stderr
    assert not (tmp_path / "out").exists()


# -- perception in training (issue 11): the interface backend learns from what agents sense ---------
def _train_cfg(**perception):
    from pssim.config import load_preset

    cfg = load_preset("quick").replace(scenario={"N": 12, "R0": 30.0, "target": [100.0, 100.0], "steps": 120},
                                       training={"runs": 1, "episodes": 1, "snapshots": [], "checkpoint_every": 1})
    return cfg.replace(perception=perception) if perception else cfg


def test_the_kernel_refuses_an_arena_it_does_not_have(tmp_path):
    from pssim.config import ConfigError
    from pssim.training import train

    cfg = _train_cfg().replace(arena={"wall": "square", "wall_radius_m": 400.0})
    with pytest.raises(ConfigError, match="does not model \\[arena\\]"):
        train(cfg, tmp_path / "k", progress=False)
    assert not (tmp_path / "k").exists()


PERCEPTIONS = [dict(model="range_bearing", range_m=25.0),
               dict(model="range_bearing", range_m=40.0, packet_loss=0.3, bearing_noise_deg=10.0, latency_steps=2,
                    target_bearing_noise_deg=5.0),
               dict(latency_steps=3), dict(target_bearing_noise_deg=8.0)]


@pytest.mark.parametrize("per", PERCEPTIONS)
def test_the_kernel_trains_with_a_perception_model_as_the_reference_does(tmp_path, per):
    from pssim.policy import Policy
    from pssim.training import train

    cfg = _train_cfg(**per).replace(training={"episodes": 2})
    train(cfg, tmp_path / "k", progress=False)
    train(cfg, tmp_path / "i", backend="interface", progress=False)
    a, b = (Policy.load(tmp_path / x / "run_000" / "policy.json").H for x in ("k", "i"))
    assert np.allclose(a, b, rtol=0, atol=1e-11)
    exact = tmp_path / "e"
    train(_train_cfg().replace(training={"episodes": 2}), exact, progress=False)
    assert not np.allclose(a, Policy.load(exact / "run_000" / "policy.json").H)  # the model changed the learning


@pytest.mark.parametrize("per", PERCEPTIONS)
def test_the_fused_rollout_senses_as_the_world_path_bit_for_bit(per):
    from pssim.config import PerceptionConfig, ScenarioConfig
    from pssim.kinematic import KinematicWorld
    from pssim.policy import load_policy
    from pssim.rollout import rollout

    pol = load_policy(None)
    sc = ScenarioConfig(N=30, R0=100.0, target=(600.0, 600.0), target_velocity=(0.1, 0.0), steps=300)
    w = KinematicWorld(sc, perception=make_perception(PerceptionConfig(**per), pol.k))
    a = rollout(w, pol, 300, 3, sigma_deg=4.0, path="world")
    b = rollout(w, pol, 300, 3, sigma_deg=4.0, path="auto")
    assert b.path == "fast" and a.path == "world"
    for f in ("polarization", "elongation", "centroid_distance", "arrival_step", "state_counts", "action_counts",
              "longitudinal_order"):
        assert np.array_equal(getattr(a, f), getattr(b, f), equal_nan=True), f


def test_interface_training_learns_from_the_perceived_neighbours(tmp_path):
    from pssim.policy import Policy
    from pssim.training import train

    def trained(name, cfg):
        train(cfg, tmp_path / name, backend="interface", progress=False)
        return Policy.load(tmp_path / name / "run_000" / "policy.json").H

    exact = trained("exact", _train_cfg())
    # a range that hears everyone, no loss, no noise: the same learning as exact perception
    wide = trained("wide", _train_cfg(model="range_bearing", range_m=1e9))
    assert np.allclose(wide, exact, rtol=1e-9, atol=1e-12)
    # a range that hears no one: the neighbour bin is always "aligned", so H differs
    deaf = trained("deaf", _train_cfg(model="range_bearing", range_m=1e-6))
    assert not np.allclose(deaf, exact)


# -- the perception models' random numbers (docs/model.md 16.1) -------------------------------------
def test_the_draws_are_numpys_sfc64_word_for_word():
    """The numba generator in the fused loops and on the World path is numpy's SFC64 from the
    same state: 1000 words of each of the two generators equal ``SFC64.random_raw``."""
    from numba import njit

    from pssim.fast.sense import sfc64_step
    from pssim.perception import perception_seed, perception_streams

    @njit
    def words(st, g, n):
        out = np.empty(n, dtype=np.uint64)
        for i in range(n):
            out[i], st[g, 0], st[g, 1], st[g, 2], st[g, 3] = sfc64_step(st[g, 0], st[g, 1], st[g, 2], st[g, 3])
        return out

    ss = np.random.SeedSequence(11)
    st = perception_streams(ss)
    for g, child in enumerate(perception_seed(ss).spawn(2)):
        np.testing.assert_array_equal(words(st, g, 1000), np.random.SFC64(child).random_raw(1000))
    # the two generators are distinct streams
    st = perception_streams(ss)
    assert not np.array_equal(words(st, 0, 10), words(st, 1, 10))


def test_the_noise_table_is_the_gaussian_to_one_cell():
    """4096 equally likely angles at the normal's cell-midpoint quantiles: the distribution
    function is within 1/8192 of N(0, sigma)'s at every table angle (from both sides), the mean
    is 0, the spread 0.99984 sigma; a table 5% too wide, or of evenly spaced angles, fails this."""
    from pssim.perception import noise_table

    def worst_cdf_gap(tab, sigma_rad):
        e = np.arctan2(tab[:, 1], tab[:, 0])
        assert np.all(np.diff(e) > 0)  # ascending cells
        F = np.array([0.5 * math.erfc(-x / (sigma_rad * math.sqrt(2))) for x in e])
        j = np.arange(e.size)
        return max(np.max(np.abs(F - j / e.size)), np.max(np.abs(F - (j + 1) / e.size)))

    for sd in (0.5, 5.0, 10.0, 30.0):
        tab = noise_table(sd)
        sig = math.radians(sd)
        assert tab.shape == (4096, 2) and not tab.flags.writeable
        np.testing.assert_allclose(np.hypot(tab[:, 0], tab[:, 1]), 1.0, rtol=1e-15)
        e = np.arctan2(tab[:, 1], tab[:, 0])
        assert abs(e.mean()) < 1e-15 and abs(e.std() / sig - 0.99984) < 1e-5
        assert worst_cdf_gap(tab, sig) <= 1 / 8192 + 1e-12
        assert e.max() / sig == pytest.approx(3.668, abs=1e-3)
    # the check can fail: a spread 5% too wide, or evenly spaced angles over +-3 sigma
    sig = math.radians(10.0)
    assert worst_cdf_gap(noise_table(10.5), sig) > 1e-3
    even = np.linspace(-3 * sig, 3 * sig, 4096)
    assert worst_cdf_gap(np.column_stack([np.cos(even), np.sin(even)]), sig) > 1e-2


def test_the_loss_threshold_is_the_level_to_two_to_the_minus_32():
    """Each slot takes one generator word (agent-major, slots in ascending neighbour index) and
    is lost when the word's high 32 bits are below round(packet_loss * 2**32): over 10^6 slots,
    exactly the slots whose words say so."""
    from pssim.perception import PerceptionDraws

    cfg = PerceptionConfig(model="range_bearing", range_m=10.0, packet_loss=0.3)
    d = PerceptionDraws(cfg, np.random.SeedSequence(3), 1000, 4)
    assert int(d.loss_thr) == round(0.3 * 2 ** 32)
    ref = np.random.SFC64(perception_seed(np.random.SeedSequence(3)).spawn(2)[0])
    lost = np.concatenate([d.step().lost.ravel().copy() for _ in range(250)])
    want = (ref.random_raw(lost.size) >> np.uint64(32)) < d.loss_thr
    np.testing.assert_array_equal(lost, want)
    assert abs(lost.mean() - 0.3) < 0.002


def test_chunked_and_stepwise_draws_are_the_same_numbers():
    """The fused loops draw inside the loop from the state they keep across chunks; the World
    path draws a step at a time: the same words whichever way the steps are cut."""
    from pssim.perception import KernelPerception, PerceptionDraws

    cfg = PerceptionConfig(model="range_bearing", range_m=10.0, packet_loss=0.2, bearing_noise_deg=7.0,
                           target_bearing_noise_deg=3.0)
    a = PerceptionDraws(cfg, np.random.SeedSequence(9), 6, 3)
    b = KernelPerception(cfg, np.random.SeedSequence(9), 6, 3)
    for _ in range(5):
        a.step()
    for _ in range(5):
        b.draws.step()
    np.testing.assert_array_equal(a.state, b.draws.state)
    for x, y in zip((a.d.lost, a.d.bc, a.d.bs, a.d.tc, a.d.ts), (b.draws.d.lost, b.draws.d.bc, b.draws.d.bs,
                                                                  b.draws.d.tc, b.draws.d.ts)):
        np.testing.assert_array_equal(x, y)
