"""Issue 27: fast unit tests for the planted bugs the rest of the suite could not see.

Each test is named after the bug it catches; the comment above it names the mutation (file and
line) it was seen to fail on. They are built so that the buggy and the correct reading differ:
thresholds hit exactly, eta != 0.5, polarizations strictly between 0 and 1, directions that are
not axis-aligned, a displacement that is not the mean heading, tables checked by an independent
rational bracket rather than against themselves, the interval level checked by coverage, and
the calibration's drift figures through its own derivation on synthetic segments.
"""

from __future__ import annotations

import math
from fractions import Fraction

import numpy as np
import pytest

from evaluation.validate import bootstrap_interval
from pssim.config import AgentConfig, ScenarioConfig
from pssim.episode import train_episode
from pssim.export import UINT32_MAX, integer_thresholds
from pssim.fast.measure import measure_step
from pssim.fast.step import percept_all
from pssim.kinematic import KinematicWorld
from pssim.model import FixedRandom, aligned_box, elongation, glow_update, percept_states, polarization, run_episode
from robots import calibrate as cal
from robots.calibration_figures import derive
from robots.calibration_judge import judge


def _measure(p, h, prev_c=None):
    """pssim.fast.measure.measure_step on one step: [cx, cy, polarization, elongation, |target - c|]."""
    p = np.ascontiguousarray(p, dtype=np.float64)
    h = np.ascontiguousarray(h, dtype=np.float64)
    n = p.shape[0]
    out = np.empty(5)
    has_prev = prev_c is not None
    pcx, pcy = (float(prev_c[0]), float(prev_c[1])) if has_prev else (0.0, 0.0)
    measure_step(p, h, 1e6, 1e6, pcx, pcy, has_prev, p.copy(), False, np.full(n, -1, np.int64), np.zeros(n),
                 np.full(n, np.nan), 0, 1.0, 1e-9, out)
    return out


# -- 1. pssim/fast/_cknn.c: the exact percept's `h.r >= cos_th |r|` turned into `>` (ALIGNED) -------------
# Mutation caught: in ALIGNED (the trig-free percept, compiled C) `>=` -> `>` (5 tests failed, 2026-12-22).
@pytest.mark.parametrize("theta_deg", [30.0, 45.0, 60.0])
def test_fast_percept_is_aligned_exactly_at_the_threshold(theta_deg):
    th = math.radians(theta_deg)
    cos_th = math.cos(th)  # what pssim.episode / pssim.rollout pass: math.cos(agent.theta_th_rad)
    c, s = cos_th, math.sin(th)
    # headings (1, 0) and (0, 1); reference vectors L*(c, +-s) and L*(-+s, c) at exactly theta_th:
    # L a power of two, so the scaling is exact; check the float64 arithmetic really sits on the
    # threshold (h.r == cos_th * |r|, the strict test false) before testing the kernel on it
    for head, refs in (((1.0, 0.0), [(c, s), (c, -s)]), ((0.0, 1.0), [(-s, c), (s, c)])):
        for rx, ry in refs:
            for L in (1.0, 4.0, 1024.0):
                x, y = L * rx, L * ry
                dot = head[0] * x + head[1] * y
                norm = math.sqrt(x * x + y * y)
                assert dot == cos_th * norm and not dot > cos_th * norm, (theta_deg, head, L)
    n = 2
    for head, refs in (((1.0, 0.0), [(c, s), (c, -s)]), ((0.0, 1.0), [(-s, c), (s, c)])):
        for un in refs:              # agent 1's heading = agent 0's neighbour vector u (k = 1)
            for wt in refs:          # agent 0's target vector w = target - (0, 0)
                for L in (1.0, 1024.0):
                    px = np.array([0.0, 5000.0])
                    py = np.array([0.0, 0.0])
                    hx = np.array([head[0], un[0]])
                    hy = np.array([head[1], un[1]])
                    nbrs = np.array([[1], [0]], dtype=np.int64)
                    out = np.empty(n, np.int64)
                    percept_all(px, py, hx, hy, nbrs, L * wt[0], L * wt[1], cos_th, th, np.zeros((1, 2)), False, out)
                    # both cues on the boundary: aligned, aligned (a strict test says left or right)
                    assert out[0] == 4, (theta_deg, head, un, wt, L, int(out[0]))
                    # the reference model agrees (its bin_vectors is `>=` too)
                    ref = percept_states(np.column_stack([px, py]), np.column_stack([hx, hy]),
                                         np.array([L * wt[0], L * wt[1]]), 1, th)
                    assert ref[0] == 4


# -- 2. pssim/fast/measure.py: the elongation box along the mean heading, not the displacement ----
# Mutation caught: in measure_step `dx = cx - prev_cx if has_prev else hx / n` (and dy) -> `dx = hx / n`.
# Note: in the plain point-agent rollout the centroid's step is exactly v*dt times the mean heading,
# at any v*dt, so rollouts cannot tell the two apart; they differ wherever walls, pushes or physics
# move the agents otherwise than along their headings (the World path measures those runs too).
@pytest.mark.parametrize("step", [0.5, 1.0, 0.1])
def test_fast_elongation_is_along_the_centroid_displacement(step):
    # a queue along +x, half a unit wide; all headings point at 45 deg (e.g. pressed against a wall),
    # but the group moved along +x by `step`
    p = np.array([[0.0, 0.0], [2.0, 0.5], [4.0, 0.0], [6.0, 0.5], [8.0, 0.25]])
    h = np.tile([math.sqrt(0.5), math.sqrt(0.5)], (5, 1))
    c = p.mean(axis=0)
    prev = c - np.array([step, 0.0])
    got = _measure(p, h, prev)
    assert got[3] == pytest.approx(8.0 / 0.5, rel=1e-12)  # length 8 along x over width 0.5 across
    assert got[3] == pytest.approx(elongation(p, c - prev), rel=1e-12)
    assert abs(got[3] - elongation(p, h.mean(axis=0))) > 1.0  # the heading's box is another figure
    # a displacement across the queue: the box turns with it
    got = _measure(p, h, c - np.array([0.0, step]))
    assert got[3] == pytest.approx(0.5 / 8.0, rel=1e-12)
    # no previous centroid (step 0): the mean heading is the direction
    assert _measure(p, h)[3] == pytest.approx(elongation(p, h.mean(axis=0)), rel=1e-12)


# -- 3. and 4. robots/calibration_figures.py: drift units and the worse robot's drift -------------------------
R_WHEEL, TRACK, V, DT = 0.02, 0.05, 0.1, 0.1


def _segment(name, kind, seconds, ds, dtheta, lateral=(0.0, 0.0), planned=None, fraction=None, v=V):
    """One measured segment for two robots, with the wheel rotations a drive of wheel radius
    R_WHEEL and track TRACK needs for the distance ds and the heading change dtheta (per robot)."""
    ds, dtheta = np.asarray(ds, float), np.asarray(dtheta, float)
    right = (ds + 0.5 * TRACK * dtheta) / R_WHEEL
    left = (ds - 0.5 * TRACK * dtheta) / R_WHEEL
    planned = dtheta.mean() if planned is None else planned
    return {"name": name, "kind": kind, "v": v, "turn": planned / (seconds / DT), "fraction": fraction,
            "seconds": seconds, "planned_turn_per_period": planned / (seconds / DT), "planned_turn": planned,
            "phi_left": left.tolist(), "phi_right": right.tolist(), "dtheta": dtheta.tolist(), "ds": ds.tolist(),
            "lateral": list(lateral)}


def _synthetic_segments(drift_rad=(0.01, -0.03), lateral=(0.004, -0.001)):
    segs = [_segment("straight", "straight", 30.0, (3.0, 3.0), drift_rad, lateral=lateral, planned=0.0),
            _segment("spin_left", "spin", 5.0, (0.0, 0.0), (1.2, 1.2), v=0.0),
            _segment("spin_right", "spin", 5.0, (0.0, 0.0), (-1.2, -1.2), v=0.0)]
    for f in cal.ARC_FRACTIONS:
        for side, sgn in (("left", 1.0), ("right", -1.0)):
            segs.append(_segment(f"arc_{int(round(f * 100))}_{side}", "arc", 8.0, (0.8, 0.8),
                                 (sgn * f * 0.8, sgn * f * 0.8), fraction=f))
    return segs


# Mutation caught: in robots.calibration_figures `math.degrees(st["dtheta"][i]) / straight_min` -> `st["dtheta"][i] / straight_min`
# (drift in rad/min), or the minutes taken as seconds.
def test_calibration_drift_is_in_degrees_per_minute():
    m = derive(_synthetic_segments(drift_rad=(0.02, 0.02)), False, V, DT)
    # 0.02 rad in 30 s = 1.1459 deg in half a minute = 2.2918 deg/min
    assert m["drift_deg_per_min"] == pytest.approx(math.degrees(0.02) / 0.5, rel=1e-12)
    assert [p["drift_deg_per_min"] for p in m["per_robot"]] == pytest.approx([math.degrees(0.02) * 2] * 2, rel=1e-12)
    # the derivation's other figures come back from the synthetic drive (the segments are consistent)
    assert m["radius_m"] == pytest.approx(R_WHEEL, rel=1e-9) and m["track_m"] == pytest.approx(TRACK, rel=1e-9)
    assert m["speed_ratio"] == pytest.approx(1.0, rel=1e-12) and m["turn_gain"] == pytest.approx(1.0, rel=1e-12)
    # and the verdict is judged in those units: 2.29 deg/min is beyond the 2.0 deg/min WARN limit
    spec_fig = {"radius_left_m": R_WHEEL, "radius_right_m": R_WHEEL, "track_m": TRACK,
                "max_turn_per_period_deg": m["max_turn_per_period_deg"]}
    drift = next(c for c in judge(spec_fig, m, cal.DEFAULT_TOLERANCES, False) if c["check"] == "drift")
    assert drift["status"] == "FAIL" and "+2.292 deg/min" in drift["line"]


# Mutation caught: in robots.calibration_figures `max((p[k] for p in per), key=abs)` -> `min(..., key=abs)` (the better
# robot's drift), or a mean of the two (signed drifts cancel).
def test_calibration_keeps_the_worse_robots_drift():
    m = derive(_synthetic_segments(drift_rad=(0.01, -0.03), lateral=(0.004, -0.001)), False, V, DT)
    per = [p["drift_deg_per_min"] for p in m["per_robot"]]
    assert per == pytest.approx([math.degrees(0.01) * 2, math.degrees(-0.03) * 2], rel=1e-12)
    assert m["drift_deg_per_min"] == pytest.approx(math.degrees(-0.03) * 2, rel=1e-12)  # robot 1, sign kept
    assert m["lateral_drift_m"] == pytest.approx(0.004, rel=1e-12)  # here robot 0 is the worse one
    # the other figures are means over the robots
    assert m["straight_distance_m"] == pytest.approx(3.0, rel=1e-12)
    assert m["spread"]["drift_deg_per_min"] == pytest.approx(math.degrees(0.04) * 2, rel=1e-12)


# -- 5. pssim/export.py: thresholds floored, not rounded -------------------------------------------
# Mutation caught: in integer_thresholds `(Fraction(c) * scale) // total` -> `round(Fraction(c) * scale / total)`
# (or math.ceil). The check is an independent bracket: T * C <= 2**32 * c < (T + 1) * C exactly.
def test_export_thresholds_are_floored_not_rounded():
    rng = np.random.default_rng(11)
    rows = [rng.lognormal(0.0, 2.0, (9, 7)), rng.uniform(0.001, 5.0, (9, 15)), np.ones((9, 3)),
            np.array([[2.0, 1.0]] * 9), np.array([[1.0, 2.0]] * 9)]
    above_half = 0
    for H in rows:
        T = integer_thresholds(H)
        cum = np.cumsum(H, axis=1)  # the spec's float64 running sums
        for s in range(9):
            C = Fraction(float(cum[s, -1]))
            assert int(T[s, -1]) == UINT32_MAX
            for a in range(H.shape[1] - 1):
                x = Fraction(2**32) * Fraction(float(cum[s, a]))
                t = int(T[s, a])
                if t == UINT32_MAX:
                    assert x >= UINT32_MAX * C
                    continue
                assert t * C <= x < (t + 1) * C, (s, a, t)
                above_half += x - t * C > C / 2  # where rounding would go up
    assert above_half > 50  # the cases that tell a floor from a rounding
    # by hand: 2**32 * 2/3 = 2863311530.67 -> 2863311530; 2**32 / 3 = 1431655765.33 -> 1431655765
    assert int(integer_thresholds(np.array([[2.0, 1.0]] * 9))[0, 0]) == 2863311530
    assert int(integer_thresholds(np.array([[1.0, 2.0]] * 9))[0, 0]) == 1431655765


# -- 6. evaluation/validate/verdicts.py: the bootstrap interval's level -----------------------------
# Mutation caught: in bootstrap_interval `level: float = 0.95` -> `0.90` (or quantiles at 0.05 / 0.95).
def test_bootstrap_interval_is_95_percent_by_coverage():
    # (a) the interval holds 95% of the bootstrap distribution it is read from (exact to 2/R)
    rng = np.random.default_rng(3)
    a = rng.exponential(1.0, 25)
    seen = []

    def stat(idx):
        vals = a[idx].mean(axis=1)
        seen.append(vals)
        return vals
    lo, hi = bootstrap_interval(stat, a.size)
    vals = seen[0]
    inside = np.mean((vals >= lo) & (vals <= hi))
    assert 0.95 - 2 / vals.size <= inside <= 0.95 + 2 / vals.size, inside
    assert np.mean(vals < lo) == pytest.approx(0.025, abs=2 / vals.size)
    # (b) coverage of the true mean on synthetic normal data: about 95% (90% would give about 0.89)
    rng = np.random.default_rng(2024)
    n, reps = 40, 400
    hits = 0
    for _ in range(reps):
        x = rng.normal(0.0, 1.0, n)
        lo, hi = bootstrap_interval(lambda idx: x[idx].mean(axis=1), n, resamples=1000)
        hits += lo <= 0.0 <= hi
    assert 0.925 <= hits / reps <= 0.975, hits / reps


# -- 7. the fast path's glow damping: by 1 - eta, not eta -------------------------------------------
# Mutation caught: in pssim/episode.py run_fast_episode passing `agent.eta` instead of `1.0 - agent.eta`
# as q (or in pssim/fast/step.py glow_mark `q * G` -> `(1 - q) * G`); the model's
# pssim/model/learning.py glow_update `(1.0 - eta) * G` -> `eta * G` is caught by the hand case.
# eta = 0.5 cannot tell them apart; eta = 0.3 (dense glow) and 0.75 (lazily scaled, q = 0.25) can.
@pytest.mark.parametrize("eta", [0.3, 0.75])
def test_glow_is_damped_by_one_minus_eta(eta):
    G = glow_update(np.full((2, 9, 3), 2.0), np.array([4, 0]), np.array([1, 2]), eta)
    assert G[0, 4, 1] == pytest.approx(2.0 * (1 - eta) + 1.0) and G[0, 0, 0] == pytest.approx(2.0 * (1 - eta))
    assert G[1, 0, 2] == pytest.approx(2.0 * (1 - eta) + 1.0)
    ag = AgentConfig(eta=eta, k=2, m=5, gamma=0.0)
    sc = ScenarioConfig(N=6, steps=30, R0=8.0, target=(40.0, 10.0))
    rng = np.random.default_rng(5)
    U = rng.random((sc.steps, sc.N))
    H0 = rng.uniform(0.5, 2.0, (9, ag.m))
    H_fast, H_ref = H0.copy(), H0.copy()
    init = np.random.SeedSequence(3)
    fast = train_episode(H_fast, ag, sc, (init, None, None), random_numbers=(U, None), trace=True)
    ref = run_episode(KinematicWorld(sc), H_ref, ag, FixedRandom(init, U, None), trace=True)
    assert np.array_equal(fast.trace["actions"], ref.trace["actions"])
    assert np.allclose(H_fast, H_ref, rtol=1e-12, atol=0)


# -- 8. polarization: |mean unit heading|, with the square root -------------------------------------
# Mutation caught: pssim/fast/measure.py measure_step `out[2] = math.sqrt(...)` without the sqrt, and
# pssim/model/metrics.py polarization `np.sqrt(mean @ mean)` -> `mean @ mean`.
def test_polarization_takes_the_square_root():
    cases = [  # (headings, polarization)
        (np.array([[1.0, 0.0], [0.0, 1.0]]), math.sqrt(0.5)),                  # 90 deg apart
        (np.array([[1.0, 0.0], [1.0, 0.0], [0.0, 1.0], [0.0, -1.0]]), 0.5),     # |(2, 0)| / 4
        (np.array([[3.0, 4.0], [-5.0, 0.0], [0.0, 2.0]]), math.hypot(-0.4, 1.8) / 3),  # not unit
    ]
    for h, want in cases:
        assert polarization(h) == pytest.approx(want, rel=1e-12)
        p = np.column_stack([np.arange(len(h), dtype=float), np.zeros(len(h))])
        assert _measure(p, h)[2] == pytest.approx(want, rel=1e-12)


# -- 9. the elongation box's normal: (-d_y, d_x) ------------------------------------------------------
# Mutation caught: pssim/model/metrics.py aligned_box `perp = [-d[1], d[0]]` -> `[d[1], d[0]]` (or
# `[d[1], -d[0]]` for the corners), and pssim/fast/measure.py `b = -p[j, 0] * dy + p[j, 1] * dx` ->
# `b = p[j, 0] * dy + p[j, 1] * dx`. Axis-aligned directions cannot tell them apart.
@pytest.mark.parametrize("deg", [30.0, 45.0, 135.0, -60.0])
def test_elongation_box_normal_sign(deg):
    d = np.array([math.cos(math.radians(deg)), math.sin(math.radians(deg))])
    perp = np.array([-d[1], d[0]])
    # a box 6 long along d and 1.5 wide across it, around (2, -1); the points sit at its corners and inside
    base = np.array([2.0, -1.0])
    along = np.array([0.0, 6.0, 6.0, 0.0, 3.0, 1.0])
    across = np.array([0.0, 0.0, 1.5, 1.5, 0.75, 0.2])
    p = base + along[:, None] * d + across[:, None] * perp
    L, W, corners = aligned_box(p, d)
    assert (L, W) == (pytest.approx(6.0, rel=1e-12), pytest.approx(1.5, rel=1e-12))
    assert elongation(p, d) == pytest.approx(4.0, rel=1e-12)
    # the corners are the box's: counter-clockwise from (min along, min across), the points' own corners
    assert np.allclose(corners, p[:4], atol=1e-12)
    # the fast path's box along the same direction (the centroid moved along d)
    c = p.mean(axis=0)
    assert _measure(p, np.tile(d, (len(p), 1)), c - 0.5 * d)[3] == pytest.approx(4.0, rel=1e-12)


# -- mutation table rows 15, 20, 21 (tests/mutation_table.py): missed by the suite before -----------
# Row 15: in pssim/model/episode.py the arrival test `<= ar2` -> `< ar2` (and the fast path's). An
# agent that lands exactly on the arrival circle has arrived: the episode ends there at first arrival.
def test_an_agent_exactly_on_the_arrival_radius_has_arrived():
    from pssim.model.episode import run_episode as ref_episode

    ag = AgentConfig(k=1, m=1, eta=0.5, gamma=0.0, episode_end="first_arrival")
    sc = ScenarioConfig(N=3, steps=5, R0=1.0, target=(0.0, 0.0), v=1.0, dt=1.0, arrival_radius=5.0)
    pos = np.array([[6.0, 0.0], [50.0, 0.0], [50.0, 10.0]])
    head = np.array([[-1.0, 0.0]] * 3)
    U = np.full((sc.steps, sc.N), 0.5)

    class Placed(KinematicWorld):
        def reset(self, seed):
            super().reset(seed)
            self._pos, self._head = pos.copy(), head.copy()
            return self.observe()

    init = np.random.SeedSequence(1)
    ref = ref_episode(Placed(sc), np.ones((9, 1)), ag, FixedRandom(init, U, None))
    fast = train_episode(np.ones((9, 1)), ag, sc, (init, None, None), init_state=(pos, head), random_numbers=(U, None))
    assert ref.steps == 1 and fast.steps == 1  # at (5, 0) after one step: |w|^2 = 25 = r^2


# Row 20: in pssim/folderlock.py `_alive` answering True for a dead pid. Without flock (some file
# systems) the pid record alone decides: a dead holder's lock is taken over, a live one refuses.
def test_without_flock_a_dead_pid_is_taken_over_and_a_live_one_refuses(tmp_path, monkeypatch):
    import json
    import socket
    import subprocess
    import sys

    from pssim import folderlock

    monkeypatch.setattr(folderlock, "fcntl", None)
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    folder = tmp_path / "out"
    folder.mkdir()
    lock_file = folder / folderlock.LOCK_NAME
    lock_file.write_text(json.dumps({"pid": dead.pid, "host": socket.gethostname(), "command": "pssim train"}))
    lock = folderlock.FolderLock(folder).acquire()
    assert lock.stale is not None and lock.stale["pid"] == dead.pid
    lock.release()
    live = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(30)"])
    try:
        lock_file.write_text(json.dumps({"pid": live.pid, "host": socket.gethostname(), "command": "pssim train"}))
        with pytest.raises(folderlock.FolderBusyError, match=f"pid {live.pid}"):
            folderlock.FolderLock(folder).acquire()
    finally:
        live.kill()
        live.wait()


# Row 21: in pssim/safety.py avoid_int `near = (d < A)` -> `(d <= A)`. A reading exactly at the act
# distance leaves the command alone; one millimetre nearer, the layer acts.
def test_the_layer_acts_only_below_its_act_distance():
    from pssim.config.safety import SafetyConfig
    from pssim.safety import avoid_int, resolve_geometry

    geo = resolve_geometry(SafetyConfig(enabled=True), robot_name="epuck", radius_m=0.035,
                           wheel_radius_left_m=0.0205, wheel_radius_right_m=0.0205, track_m=0.053,
                           max_wheel_speed=6.28)
    g = geo.ints
    front = int(np.argmax(g["COS_PM"]))
    d = np.full((2, g["S"]), g["RANGE_MM"], dtype=np.int64)
    d[0, front] = g["ACT_MM"]
    d[1, front] = g["ACT_MM"] - 1
    active, wl, wr = avoid_int(d, np.array([100, 100]), np.array([0, 0]), geo)
    assert active.tolist() == [False, True]
    assert wl[0] == wr[0] and wl[1] != wr[1]  # straight on; turning away


# Row 25: in evaluation/validate/job.py TurnRecorder taking max(turns) instead of max(|turns|): a
# controller that only turns right would report a largest turn of at most 0 degrees.
def test_a_controllers_largest_turn_is_its_largest_absolute_turn():
    from evaluation.validate.job import TurnRecorder

    class RightOnly:
        m, k = 1, 1

        def decide(self, obs, act_rng, noise):
            return np.array([-0.2, -0.05]), np.zeros(2, dtype=np.int64), np.zeros(2, dtype=np.int64)

    rec = TurnRecorder(RightOnly())
    rec.decide(None, None, None)
    assert rec.largest_turn_deg == pytest.approx(math.degrees(0.2))


# Row 28: in evaluation/stress `k >= n` -> `k > n`: a policy that looks at k neighbours needs more
# than k robots, refused in one line before any robot is loaded.
def test_stress_refuses_as_many_robots_as_neighbours():
    from evaluation.stress import StressError, stress
    from pssim.policy import load_policy

    pol = load_policy(None)
    with pytest.raises(StressError, match=f"n must be larger than {pol.k}"):
        stress(pol, "epuck", "quick", n=pol.k, progress=False)
