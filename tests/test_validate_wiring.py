"""The avoidance layer, firmware in the loop and a user's controller wired into ``pssim validate``,
``pssim stress`` and ``pssim preflight`` (issues 24 and 26): settings, jobs and reports, not
monkeypatches.

Each run is tiny (8 e-pucks, one seed, tens of steps): the layer's effect on contacts is
``tests/test_validate.py``'s dense-start test; these check that every option reaches the runs
and the reports, and that impossible combinations are one line and exit 2.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from evaluation.stress import StressSettings, stress
from evaluation.stress.suite import parse_suite
from evaluation.validate import ValidationError, controller_fields, job_decider, validate
from evaluation.validate.plan import ValidationSettings
from pssim.cli import main
from pssim.config.safety import SafetyConfig
from pssim.export import export_policy
from pssim.policy import Policy, load_policy
from robots import firmware as fwmod

ROOT = Path(__file__).resolve().parents[1]
VICSEK = f"{ROOT / 'examples' / 'vicsek_controller.py'}:VicsekRule"
TINY = dict(n=10, seeds=1, steps=40, target=(0.6, 0.6), progress=False, calibrate=False, short_run="warn")
needs_cc = pytest.mark.skipif(fwmod.c_compiler() is None, reason="no C compiler")


def _controller():
    from evaluation.experiments.controllers import load_controller

    return load_controller(VICSEK, {})


def test_the_layer_is_on_by_default_and_named_off_when_asked():
    on = validate(load_policy(None), "epuck", **TINY)
    assert on["safety"]["enabled"] and on["safety"]["line"].startswith("avoidance layer: on")
    assert on["safety"]["acted_share_pybullet"] is not None and on["safety"]["sensor_ms_per_step"] > 0
    off = validate(load_policy(None), "epuck", safety=SafetyConfig(enabled=False), **TINY)
    assert off["safety"]["line"] == "avoidance layer: off" and off["safety"]["sensor_ms_per_step"] is None


def test_the_layer_steps_aside_for_faults_unless_asked_for():
    from pssim.config import FaultConfig

    faults = FaultConfig(stop_share=0.2)
    r = validate(load_policy(None), "epuck", faults=faults, **TINY)
    assert not r["safety"]["enabled"] and "does not combine it with [faults]" in r["safety"]["line"]
    with pytest.raises(ValidationError, match="cannot run with \\[faults\\]"):
        validate(load_policy(None), "epuck", faults=faults, safety=SafetyConfig(enabled=True), **TINY)


def test_an_unknown_setting_is_one_line():
    with pytest.raises(ValidationError, match="unknown setting 'seed'"):
        validate(load_policy(None), "epuck", seed=3)
    assert ValidationSettings(n=9).n == 9


def test_jobs_carry_a_controller_as_its_spec_and_a_policy_as_before():
    pol = load_policy(None)
    assert set(controller_fields(pol)) == {"policy"}  # the form stress run keys were made with
    assert isinstance(job_decider(controller_fields(pol)), Policy)
    ctrl = _controller()
    fields = controller_fields(ctrl)
    assert fields["controller"]["kind"] == "custom" and job_decider(fields).m == ctrl.m


def test_validate_runs_a_users_controller(tmp_path, capsys):
    out = tmp_path / "v"
    rc = main(["validate", "--controller", VICSEK, "--controller-args", '{"radius": 0.3}', "--n", "10", "--seeds",
               "1", "--steps", "40", "--target", "0.6", "0.6", "--short-run", "warn", "--no-calibrate",
               "--no-progress", "--workers", "1", "--json", "--out", str(out)])
    assert rc == 0
    printed = json.loads(capsys.readouterr().out)
    assert printed["safety"].startswith("avoidance layer: on")
    rep = json.loads((out / "validation.json").read_text())
    assert rep["policy"]["controller"] == VICSEK and rep["policy"]["m"] == 1
    assert rep["largest_commanded_turn_deg"] is not None and rep["largest_commanded_turn_deg"] > 0
    md = (out / "validation.md").read_text()
    assert f"- Controller: `{VICSEK}`" in md and "- Safety: avoidance layer: on" in md


@pytest.mark.parametrize("argv, words", [
    (["--controller", VICSEK, "--policy", "x.json"], "not both"),
    (["--firmware", "nowhere", "--controller", VICSEK], "does not take --controller"),
    (["--firmware", "nowhere", "--safety", "off"], "needs the layer on"),
])
def test_impossible_combinations_are_one_line(tmp_path, capsys, argv, words):
    rc = main(["validate", *argv, "--n", "10", "--seeds", "1", "--steps", "20", "--no-calibrate", "--no-progress",
               "--short-run", "warn", "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and words in err[0] and "Traceback" not in err[0]
    assert not (tmp_path / "o").exists()


@needs_cc
def test_firmware_in_the_loop_drives_the_robots_and_agrees_with_python(tmp_path):
    """``firmware=DIR``: the C policy and layer drive the PyBullet robots; the Python policy,
    deciding alongside on the same observations and draws, picks the same action every time.
    A planted bug in the header's thresholds (state 0 always takes action 0) is counted."""
    pol = load_policy(None)
    export_policy(pol, "c", tmp_path / "fw")
    py = validate(pol, "epuck", **TINY)
    fw = validate(pol, "epuck", firmware=tmp_path / "fw", **TINY)
    sf = fw["safety"]
    assert sf["firmware"] and Path(sf["firmware"]).is_file()
    assert sf["firmware_decisions"] == TINY["n"] * TINY["steps"] and sf["firmware_action_mismatches"] == 0
    # the C drove: wheel commands in integer mrad/s, so the run is close to the Python one, not equal
    a, b = py["runs"]["pybullet"][0], fw["runs"]["pybullet"][0]
    assert a["mean_path_length"] == pytest.approx(b["mean_path_length"], rel=0.05)
    broken = tmp_path / "broken"
    broken.mkdir()
    text = (tmp_path / "fw" / "pssim_policy.h").read_text()
    row = text.index("{", text.index("PSSIM_TABLE_ATTR = {") + len("PSSIM_TABLE_ATTR = {"))
    end = text.index("}", row)
    (broken / "pssim_policy.h").write_text(text[:row + 1] + ", ".join(["4294967295u"] * pol.m) + text[end:])
    bad = validate(pol, "epuck", firmware=broken, **TINY)
    assert bad["safety"]["firmware_action_mismatches"] > 0


@needs_cc
def test_firmware_of_another_policy_is_refused(tmp_path):
    other = Policy(load_policy(None).H[:, :3].copy(), dtheta_deg=5.0)
    export_policy(other, "c", tmp_path / "fw")
    with pytest.raises(ValidationError, match="the firmware has m = 3 actions"):
        validate(load_policy(None), "epuck", firmware=tmp_path / "fw", **TINY)


SUITE = """
name = "tiny"
[settings]
n = 10
seeds = 1
steps = 0
target_seconds = 3
[thresholds]
healthy_arrived = 0.5
[[perturbation]]
name = "latency"
field = "perception.latency_steps"
levels = [0]
"""  # level 0 is the field's default: the nominal run is the only one


def test_stress_runs_a_controller_with_the_layer(tmp_path):
    import tomllib

    st = parse_suite(tomllib.loads(SUITE), "tiny.toml")
    rep = stress(_controller(), "epuck", st, StressSettings(progress=False, safety=SafetyConfig(enabled=True)),
                 out_dir=tmp_path / "s")
    assert rep["policy"]["controller"] == VICSEK and rep["safety"]["line"].startswith("avoidance layer: on")
    md = (tmp_path / "s" / "stress.md").read_text()
    assert f"Controller `{VICSEK}`; avoidance layer: on" in md
    assert rep["cost"]["runs"] == 1  # (the bare robots' report: tests/test_stress.py's end-to-end suite)
