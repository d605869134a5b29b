"""pssim preflight: the verdict, its findings, resuming, and planted defects that change it."""

import json

import numpy as np
import pytest

from evaluation.preflight import _save, judge, preflight

FINE = {"calibrate": {"verdict": "PASS", "checks": []},
        "validate": {"outcome": "PASS", "verdicts": [{"check": "contacts", "label": "robot-robot contacts",
                                                      "outcome": "PASS", "line": "PASS contacts"}]},
        "stress": {"summary": "", "fails_at": {}},
        "export": {"files": []},
        "firmware": {"steps": 10, "decisions": 100, "action_mismatches": 0, "state_mismatches": 0,
                     "first_mismatch": None}}


def test_fine_is_ready():
    assert judge(FINE)["verdict"] == "ready"


def test_a_robot_whose_calibration_fails_is_not_ready():
    res = {**FINE, "calibrate": {"verdict": "FAIL", "checks": [{"check": "track", "status": "FAIL",
                                                                 "line": "FAIL track: 20% off"}]}}
    s = judge(res)
    assert s["verdict"].startswith("not ready: calibration fails") and s["findings"][0]["section"] == "calibrate"


def test_a_policy_that_saturates_is_not_ready():
    v = {"check": "saturation", "label": "commands beyond the wheel limit (share)", "outcome": "FAIL",
         "line": "FAIL commands beyond the wheel limit (share): mean 0.6"}
    s = judge({**FINE, "validate": {"outcome": "FAIL", "verdicts": [v]}})
    assert s["verdict"].startswith("not ready") and "wheel limit" in s["verdict"]


def test_an_undecided_check_is_a_limit_not_ready():
    v = {"check": "polarization", "label": "polarization, steady window", "outcome": "INCONCLUSIVE",
         "line": "INCONCLUSIVE polarization, steady window: difference 0.048 (95% CI -0.02 to 0.12) straddles 0.05"}
    s = judge({**FINE, "validate": {"outcome": "INCONCLUSIVE", "verdicts": [v]}})
    assert s["verdict"].startswith("ready with limits: undecided at these seeds")


def test_a_task_most_seeds_miss_is_a_limit():
    """The validation's checks compare the twin and PyBullet; a policy whose robots do not all
    arrive in every seed is not 'ready' even when both worlds agree on it."""
    task = {"seeds": 10, "success_seeds": 2, "arrived_fraction_mean": 0.91}
    s = judge({**FINE, "validate": {**FINE["validate"], "task": task}})
    assert s["verdict"] == ("ready with limits: the task: every robot reached the target in 2 of 10 seeds in "
                            "PyBullet (on average 91% of the robots)")
    assert judge({**FINE, "validate": {**FINE["validate"], "task": {**task, "success_seeds": 10}}})["verdict"] == "ready"
    undecided = [{"check": c, "label": c, "outcome": "INCONCLUSIVE", "line": f"INCONCLUSIVE {c}"} for c in "abc"]
    s = judge({**FINE, "validate": {"outcome": "INCONCLUSIVE", "verdicts": undecided, "task": task}})
    assert s["findings"][0]["text"].startswith("the task:")  # before the undecided checks, among the top three


def test_stress_failure_is_a_limit():
    s = judge({**FINE, "stress": {"summary": "", "fails_at": {"packet_loss": 0.5}}})
    assert s["verdict"].startswith("ready with limits: fails under stress")


import pybullet  # noqa: E402,F401  (declared in the physics extra)


def test_firmware_table_shifted_by_one_turns_the_verdict(tmp_path):
    from robots.firmware import c_compiler
    if c_compiler() is None:
        pytest.skip("no C compiler")
    from pssim.export import c_header, integer_thresholds
    from pssim.policy import load_policy
    for name in ("calibrate", "validate", "stress"):  # the slow steps, planted as finished
        _save(tmp_path / "ok", name, FINE[name])
        _save(tmp_path / "bad", name, FINE[name])
    ok = preflight("epuck", None, tmp_path / "ok", seeds=1, suite="quick", n=10)
    assert ok["verdict"] == "ready"
    html = (tmp_path / "ok" / "report.html").read_text()
    assert "<b>ready</b>" in html and "href='#calibrate'" in html
    pol = load_policy(None)
    fw = tmp_path / "bad" / "firmware"
    fw.mkdir(parents=True)
    (fw / "pssim_policy.h").write_text(c_header(pol, thresholds=np.roll(integer_thresholds(pol.H), 1, axis=0)))
    _save(tmp_path / "bad", "export", {"files": [str(fw / "pssim_policy.h")]})
    bad = preflight("epuck", None, tmp_path / "bad", seeds=1, suite="quick", n=10)
    assert bad["verdict"].startswith("not ready: firmware disagrees")
    # resumes: a second run redoes nothing and gives the same verdict
    again = preflight("epuck", None, tmp_path / "bad", seeds=1, suite="quick", n=10)
    assert again["verdict"] == bad["verdict"]
    assert json.loads((tmp_path / "bad" / "preflight.json").read_text())["summary"]["verdict"] == bad["verdict"]
