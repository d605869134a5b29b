"""The verdict rule of pssim validate on synthetic per-seed figures (no physics): PASS when the
bootstrap 95% interval lies inside the tolerance, FAIL when wholly outside, INCONCLUSIVE when it
straddles it or the figure cannot be decided; lines without None or unrounded floats; the
opening paragraph names the dominant cause; the scenario must be decidable."""

import re

import numpy as np
import pytest

from evaluation.validate import (
    DEFAULT_TOLERANCES,
    FAIL,
    INCONCLUSIVE,
    MIN_SEEDS,
    PASS,
    ValidationError,
    seed_stat,
    bootstrap_interval,
    decidable_scenario,
    decide,
    explain,
    overall,
    verdicts,
)
from robots.spec import load_robot

V, DIAM = 0.1, 0.07
TWIN = {"polarization_aligned": 0.90, "polarization_steady_mean": 0.80, "elongation_steady": 2.0,
        "first_arrival_s": 40.0, "success": 1.0, "mean_path_to_arrival": 5.0, "nav_mean_speed_m_s": V}
PHYS = {"nav_contacts_per_robot_minute": 0.2, "nav_impact_speeds_m_s": [0.02, 0.03],
        "nav_min_centre_distance_p5_m": 1.3 * DIAM, "nav_saturated_fraction": 0.02,
        "nav_turn_achieved_over_planned": 0.99, "nav_stuck_time_share": 0.0, "tipped_robots": 0}
SPREAD = np.array([-2.0, -1.0, 0.0, 1.0, 2.0, -1.5, 1.5, -0.5, 0.5, 0.0])  # mean 0, 10 seeds


def _runs(pyb=None, twin=None, n=10):
    """Per-seed summaries: the twin's figures, and PyBullet's = the twin's + PHYS unless given
    (a value per seed as a list/array, or one value for all seeds)."""
    def per_seed(d, i):
        return {k: (v[i] if isinstance(v, (list, np.ndarray)) and k != "nav_impact_speeds_m_s" else v)
                for k, v in d.items()}
    k = [per_seed({**TWIN, **(twin or {})}, i) for i in range(n)]
    p = [per_seed({**TWIN, **PHYS, **(pyb or {})}, i) for i in range(n)]
    return {"kinematic": k, "pybullet": p}


def _by_check(runs, tol=DEFAULT_TOLERANCES):
    return {v["check"]: v for v in verdicts(runs, tol, v=V, diameter=DIAM)}


def test_identical_worlds_pass_every_verdict():
    got = _by_check(_runs())
    assert {c: v["outcome"] for c, v in got.items()} == dict.fromkeys(got, PASS)
    assert len(got) == 14


def test_decide_inside_straddling_outside():
    assert decide(-0.01, 0.01, -0.05, 0.05) == PASS
    assert decide(0.03, 0.07, -0.05, 0.05) == INCONCLUSIVE
    assert decide(-0.07, -0.03, -0.05, 0.05) == INCONCLUSIVE
    assert decide(0.06, 0.09, -0.05, 0.05) == FAIL
    assert decide(-0.2, -0.06, -0.05, 0.05) == FAIL
    assert decide(0.05, 0.05, -0.05, 0.05) == PASS  # the tolerance itself passes
    assert decide(float("nan"), 0.0, -1, 1) == INCONCLUSIVE


# (check, the PyBullet figure as a function of an offset around which the seeds spread,
#  offset inside, straddling, outside) with DEFAULT_TOLERANCES and the TWIN figures; the
#  seeds spread by SPREAD x the given scale around the offset
PAIRED = [
    ("polarization_aligned", lambda d: 0.90 + d, 0.01, 0.05, 0.12, 0.004),  # absolute 0.05
    ("polarization_aligned", lambda d: 0.90 - d, 0.01, 0.05, 0.12, 0.004),
    ("polarization_steady_mean", lambda d: 0.80 + d, 0.01, 0.05, 0.12, 0.004),
    ("elongation_steady", lambda d: 2.0 * (1 + d), 0.05, 0.25, 0.5, 0.02),  # relative 0.25
    ("elongation_steady", lambda d: 2.0 * (1 - d), 0.05, 0.25, 0.5, 0.02),
    ("first_arrival_s", lambda d: 40.0 * (1 + d), 0.05, 0.20, 0.45, 0.02),  # relative 0.20
    ("mean_path_to_arrival", lambda d: 5.0 * (1 + d), 0.03, 0.15, 0.35, 0.02),  # relative 0.15
    ("nav_mean_speed_m_s", lambda d: V * (1 - d), 0.05, 0.20, 0.45, 0.02),  # ratio 1 +/- 0.2
]


@pytest.mark.parametrize("check, figure, inside, edge, outside, scale", PAIRED)
def test_paired_interval_rule(check, figure, inside, edge, outside, scale):
    for offset, expected in ((inside, PASS), (edge, INCONCLUSIVE), (outside, FAIL)):
        values = np.array([figure(offset + scale * s) for s in SPREAD])
        got = _by_check(_runs({check: values}))
        v = got[check]
        assert v["outcome"] == expected, (offset, v["line"])
        lo, hi = v["interval"]
        assert lo <= v["statistic"] <= hi
        others = {c: x["outcome"] for c, x in got.items() if c != check}
        assert set(others.values()) == {PASS}, f"only {check} may change: {others}"


def test_success_rate_interval():
    assert _by_check(_runs({"success": [1.0] * 10}))["success"]["outcome"] == PASS
    assert _by_check(_runs({"success": [1.0] * 7 + [0.0] * 3}))["success"]["outcome"] == INCONCLUSIVE
    assert _by_check(_runs({"success": [0.0] * 8 + [1.0] * 2}))["success"]["outcome"] == FAIL


# (check, key in the PyBullet summary, per-seed value inside, straddling, outside, spread)
THRESHOLDS = [
    ("contacts_per_robot_minute", "nav_contacts_per_robot_minute", 0.3, 1.0, 3.0, 0.1),  # <= 1
    ("saturated_fraction", "nav_saturated_fraction", 0.03, 0.10, 0.3, 0.01),  # <= 0.1
    ("stuck_time_share", "nav_stuck_time_share", 0.01, 0.05, 0.2, 0.005),  # <= 0.05
    ("turn_achieved_over_planned", "nav_turn_achieved_over_planned", 1.02, 1.10, 1.4, 0.01),  # 1 +/- 0.1
    ("turn_achieved_over_planned", "nav_turn_achieved_over_planned", 0.98, 0.90, 0.6, 0.01),
    ("min_centre_distance", "nav_min_centre_distance_p5_m", 1.2 * DIAM, 0.9 * DIAM, 0.5 * DIAM, 0.01 * DIAM),
]


@pytest.mark.parametrize("check, key, inside, edge, outside, spread", THRESHOLDS)
def test_threshold_interval_rule(check, key, inside, edge, outside, spread):
    for centre, expected in ((inside, PASS), (edge, INCONCLUSIVE), (outside, FAIL)):
        got = _by_check(_runs({key: centre + spread * SPREAD}))
        assert got[check]["outcome"] == expected, (centre, got[check]["line"])
        assert {c: x["outcome"] for c, x in got.items() if c != check} == dict.fromkeys(
            [c for c in got if c != check], PASS)


def test_impact_speed_is_the_pooled_95th_percentile():
    gentle = [list(np.linspace(0.01, 0.05, 20)) for _ in range(10)]
    hard = [list(np.linspace(0.15, 0.2, 20)) for _ in range(10)]
    assert _by_check(_runs({"nav_impact_speeds_m_s": gentle}))["impact_speed_p95"]["outcome"] == PASS
    v = _by_check(_runs({"nav_impact_speeds_m_s": hard}))["impact_speed_p95"]
    assert v["outcome"] == FAIL and v["statistic"] == pytest.approx(np.quantile(np.concatenate(hard), 0.95))
    # the limit scales with the scenario speed
    fast = {v["check"]: v for v in verdicts(_runs({"nav_impact_speeds_m_s": hard}), DEFAULT_TOLERANCES,
                                            v=0.3, diameter=DIAM)}
    assert fast["impact_speed_p95"]["outcome"] == PASS
    none = _by_check(_runs({"nav_impact_speeds_m_s": []}))["impact_speed_p95"]
    assert none["outcome"] == PASS and "no robot-robot contact" in none["line"]


@pytest.mark.parametrize("tipped, allowed, outcome", [(0, 0, PASS), ([0] * 9 + [1], 0, FAIL), (1, 10, PASS),
                                                      (2, 10, FAIL)])
def test_tipped_robots_are_counted_over_all_seeds(tipped, allowed, outcome):
    got = _by_check(_runs({"tipped_robots": tipped}), {**DEFAULT_TOLERANCES, "tipped": allowed})
    assert got["tipped_robots"]["outcome"] == outcome


def test_too_few_seeds_is_inconclusive():
    for n in range(1, MIN_SEEDS):
        got = _by_check(_runs(n=n))
        assert {v["outcome"] for c, v in got.items() if c != "tipped_robots"} == {INCONCLUSIVE}
        assert all("too few seeds" in v["line"] for c, v in got.items() if c != "tipped_robots")
    assert {v["outcome"] for v in _by_check(_runs(n=MIN_SEEDS)).values()} == {PASS}


def test_nobody_arrived_in_either_world_is_inconclusive():
    none = {"first_arrival_s": None, "mean_path_to_arrival": None, "success": 0.0}
    got = _by_check(_runs(none, twin=none))
    for c in ("first_arrival_s", "mean_path_to_arrival"):
        assert got[c]["outcome"] == INCONCLUSIVE and "nobody arrived in either world" in got[c]["line"]
    assert overall(list(got.values())) == INCONCLUSIVE


def test_only_the_twin_arriving_fails():
    got = _by_check(_runs({"first_arrival_s": None, "mean_path_to_arrival": None}))
    assert got["first_arrival_s"]["outcome"] == FAIL and "nobody arrived in PyBullet" in got["first_arrival_s"]["line"]


def test_overall_outcome():
    mk = lambda *o: [{"outcome": x} for x in o]  # noqa: E731
    assert overall(mk(PASS, PASS)) == PASS
    assert overall(mk(PASS, INCONCLUSIVE)) == INCONCLUSIVE
    assert overall(mk(INCONCLUSIVE, FAIL, PASS)) == FAIL


_UNROUNDED = re.compile(r"\d\.\d{5,}")


@pytest.mark.parametrize("runs", [
    _runs(), _runs(n=1), _runs(n=2),
    _runs({"first_arrival_s": None, "mean_path_to_arrival": None}, twin={"first_arrival_s": None,
                                                                         "mean_path_to_arrival": None}),
    _runs({"nav_mean_speed_m_s": None, "nav_saturated_fraction": None, "nav_impact_speeds_m_s": None,
           "nav_turn_achieved_over_planned": None, "tipped_robots": None, "elongation_steady": 1.234567891}),
])
def test_no_none_and_no_unrounded_floats_in_lines(runs):
    for v in verdicts(runs, DEFAULT_TOLERANCES, v=V, diameter=DIAM):
        assert "None" not in v["line"] and "nan" not in v["line"].lower(), v["line"]
        assert not _UNROUNDED.search(v["line"]), v["line"]
        assert v["line"].split()[0] == v["outcome"] in (PASS, FAIL, INCONCLUSIVE)


def test_bootstrap_is_seeded_and_holds_95_percent_of_the_resamples():
    """Seeded (the same interval on every call, another with another seed), resampling the seeds
    with replacement, and 95%: the interval holds 95% of the resampled statistics with 2.5% on
    either side (issue 27: "covers the mean" held at any level)."""
    a = np.array([1.3, 2.17, 3.05, 4.9, 10.2, 0.51, 7.7, 2.61])
    seen = []

    def mean_of(idx):
        assert idx.shape == (2000, a.size) and idx.min() >= 0 and idx.max() < a.size
        seen.append(a[idx].mean(axis=1))
        return seen[-1]
    one = bootstrap_interval(mean_of, a.size)
    assert one == bootstrap_interval(mean_of, a.size) and np.array_equal(seen[0], seen[1])
    assert bootstrap_interval(mean_of, a.size, seed=1) != one
    vals = seen[0]
    assert len(np.unique(vals)) > 1000  # resampled with replacement, not permuted (always the mean)
    tol = 2 / vals.size
    assert np.mean(vals < one[0]) == pytest.approx(0.025, abs=tol)
    assert np.mean(vals > one[1]) == pytest.approx(0.025, abs=tol)
    # another level gives the matching share; non-finite statistics are left out
    half = bootstrap_interval(mean_of, a.size, level=0.5)
    assert np.mean((seen[-1] >= half[0]) & (seen[-1] <= half[1])) == pytest.approx(0.5, abs=tol)
    assert one[0] < half[0] < half[1] < one[1]
    with_nan = bootstrap_interval(lambda idx: np.where(idx[:, 0] == 0, np.nan, a[idx].mean(axis=1)), a.size)
    assert all(np.isfinite(with_nan))
    assert all(np.isnan(bootstrap_interval(lambda idx: np.full(idx.shape[0], np.nan), a.size)))  # no interval


def test_sample_standard_deviation():
    st = seed_stat([1.0, 2.0, 3.0, None])
    assert st["std"] == pytest.approx(1.0) and st["n"] == 3 and st["median"] == 2.0  # ddof=1: 1, ddof=0: 0.816
    assert seed_stat([5.0])["std"] is None


def _report(pyb=None, twin=None, n=10, **extra):
    runs = _runs(pyb, twin, n)
    vs = verdicts(runs, DEFAULT_TOLERANCES, v=V, diameter=DIAM)
    agg = {w: {k: seed_stat([s.get(k) for s in runs[w]]) for k in runs[w][0]} for w in runs}
    rep = {"verdicts": vs, "aggregate": agg, "robot": {"name": "kilobot", "track": 0.024, "wheel_radius": 0.005},
           "outcome": overall(vs), "seeds": list(range(n)), "scenario": {"v": V, "dt": 0.1},
           "physics": {"saturation": "curvature"}, "max_turn_per_period_deg": 2.5, "largest_commanded_turn_deg": 35,
           "steps": 600, "scenario_notes": {"twin_needs_steps": 500}}
    rep.update(extra)
    return rep


def test_paragraph_names_the_dominant_cause():
    slow = _report({"nav_saturated_fraction": 0.91 + 0.005 * SPREAD, "nav_mean_speed_m_s": V * (0.6 + 0.01 * SPREAD),
                    "first_arrival_s": 68.0 + SPREAD})
    text = explain(slow)
    assert text.startswith("Verdict: FAIL")
    assert "Dominant cause: 91% of commands exceeded the kilobot's wheel limit" in text
    assert "slowed the robots to 60% of the twin's speed, so the first arrival came 1.7x later" in text
    track = explain(_report({"nav_turn_achieved_over_planned": 1.8 + 0.01 * SPREAD}))
    assert "Dominant cause: the robots turned 1.80x" in track and "track" in track
    pushed = explain(_report({"nav_turn_achieved_over_planned": 0.7 + 0.01 * SPREAD,
                              "nav_contacts_per_robot_minute": 15 + SPREAD}))
    assert "Dominant cause: robots touched each other 15 times per robot-minute" in pushed
    calib = explain(_report(calibration={"verdict": FAIL, "lines": ["FAIL drift: yaw drift 3 deg/min"]}))
    assert "Dominant cause: the kilobot alone failed its calibration (drift: yaw drift 3 deg/min)" in calib


def test_paragraph_says_what_held_and_what_cannot_be_decided():
    good = explain(_report())
    assert good.startswith("Verdict: PASS") and "Dominant cause" not in good and "first arrival" in good
    none = {"first_arrival_s": None, "mean_path_to_arrival": None}
    assert "Nobody arrived in either world within 600 steps" in explain(_report(none, twin=none))
    assert "With 2 seeds there is no 95% interval" in explain(_report(n=2))


# -- the scenario ---------------------------------------------------------------------------------
def test_defaults_scale_with_the_robot():
    ep, kb = load_robot("epuck"), load_robot("kilobot")
    sc, notes = decidable_scenario(ep, 20)
    assert sc.target == (3.0, 3.0) and sc.v == 0.1 and sc.R0 == 0.5
    assert notes["twin_needs_steps"] < sc.steps <= 2 * notes["twin_needs_steps"] + 100
    sk, nk = decidable_scenario(kb, 20)
    assert sk.v < 0.01 and sk.target[0] < 1.0 and sk.R0 < sc.R0 and sk.arrival_radius <= sc.arrival_radius
    assert np.hypot(*sk.target) > sk.R0 + sk.arrival_radius  # decidable
    assert sk.steps >= nk["twin_needs_steps"]  # long enough for the slow robot


def test_target_inside_start_disc_is_refused():
    with pytest.raises(ValidationError, match="within the start disc plus the arrival radius"):
        decidable_scenario(load_robot("epuck"), 20, target=(0.4, 0.4))


def test_short_run_refused_extended_or_kept():
    ep = load_robot("epuck")
    with pytest.raises(ValidationError, match="too few for the twin to arrive.*--steps >= "):
        decidable_scenario(ep, 20, steps=100)
    sc, notes = decidable_scenario(ep, 20, steps=100, short_run="extend")
    assert sc.steps == notes["twin_needs_steps"] > 100 and "extended" in notes["short_run"]
    sc, notes = decidable_scenario(ep, 20, steps=100, short_run="warn")
    assert sc.steps == 100 and "kept as asked" in notes["short_run"]
