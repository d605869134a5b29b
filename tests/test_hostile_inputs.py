"""Hostile input files and option values (issue 25, the input half): each is refused before use
with one line on stderr and exit status 2, never a traceback, a hang or an out-of-memory kill."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from pssim.errors import PssimError
from pssim.policy import Policy, PolicyFileError, target_seeking_H
from cli_run import cli

MAX_JSON_DEPTH = 64  # pssim.fileio.MAX_JSON_DEPTH (checked below)

ROOT = Path(__file__).resolve().parents[1]
EPUCK = (ROOT / "urdf" / "epuck.urdf").read_text()


def refused(argv, needle: str) -> str:
    rc, _, err = cli(*argv)
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert rc == 2 and len(lines) == 1 and lines[0].startswith("pssim: error:"), err
    assert needle in lines[0], lines[0]
    return lines[0]


def _sub(*argv: str, env=None, timeout=120) -> subprocess.CompletedProcess:
    """``python -m pssim ARGV`` in a child limited to 2 GiB of address space (so a reader that does
    not stop fails fast with MemoryError instead of waking the OOM killer)."""
    import resource

    def limit():
        resource.setrlimit(resource.RLIMIT_AS, (2 << 30, 2 << 30))
    return subprocess.run([sys.executable, "-m", "pssim", *argv], capture_output=True, text=True, timeout=timeout,
                          preexec_fn=limit, env=env)


def _one_line(proc, needle):
    lines = [ln for ln in proc.stderr.splitlines() if ln.strip()]
    assert proc.returncode == 2 and "Traceback" not in proc.stderr, proc.stderr[-2000:]
    assert len(lines) == 1 and needle in lines[0], proc.stderr


def _policy_text(**changes) -> str:
    d = Policy(target_seeking_H()).to_dict()
    d.update(changes)
    return json.dumps(d)


# -- bounded reading: regular files only, a size cap ---------------------------------------------------
def test_policy_from_dev_zero_is_refused_at_once():
    _one_line(_sub("evaluate", "--policy", "/dev/zero", "--out", "never-written", "--seeds", "1"), "not a regular file")
    _one_line(_sub("inspect", "/dev/zero"), "is a device")


def test_policy_from_a_fifo_is_refused_without_blocking(tmp_path):
    fifo = tmp_path / "p.json"
    os.mkfifo(fifo)
    _one_line(_sub("inspect", str(fifo), timeout=60), "is a FIFO, not a regular file")


def test_policy_and_urdf_folders_are_one_line(tmp_path):
    refused(["inspect", str(tmp_path)], "is a folder, not a file")
    d = tmp_path / "x.urdf"
    d.mkdir()
    refused(["robots", "inspect", str(d)], "is a folder, not a file")


def test_policy_size_cap_default_and_settable(tmp_path, monkeypatch):
    from pssim.policy import MAX_POLICY_BYTES

    assert MAX_POLICY_BYTES == 16 * 1024 * 1024
    big = tmp_path / "big.json"
    text = _policy_text(provenance={"pad": "x" * (MAX_POLICY_BYTES + 10)})
    big.write_text(text)
    refused(["inspect", str(big)], f"over the limit of {MAX_POLICY_BYTES} bytes (PSSIM_MAX_POLICY_BYTES sets it)")
    small = tmp_path / "small.json"
    small.write_text(_policy_text())
    assert cli("inspect", str(small))[0] == 0
    monkeypatch.setenv("PSSIM_MAX_POLICY_BYTES", "1000")
    refused(["inspect", str(small)], "over the limit of 1000 bytes")
    monkeypatch.setenv("PSSIM_MAX_POLICY_BYTES", "lots")
    refused(["inspect", str(small)], "PSSIM_MAX_POLICY_BYTES must be a number of bytes")


def test_bounded_reader_stops_at_the_limit_even_if_the_size_lies(tmp_path):
    # /proc files report size 0 and then deliver bytes: the read itself stops at limit + 1
    from pssim.fileio import read_bounded_bytes

    with pytest.raises(PssimError, match="over the limit of 10 bytes"):
        read_bounded_bytes("/proc/self/status", limit=10)
    assert read_bounded_bytes("/proc/self/status", limit=1 << 20).startswith(b"Name:")


# -- JSON depth and numbers ----------------------------------------------------------------------------------
@pytest.mark.parametrize("depth", [MAX_JSON_DEPTH + 1, 5000, 200_000])
def test_deeply_nested_policy_json_is_one_line(tmp_path, depth):
    f = tmp_path / "deep.json"
    f.write_text(_policy_text(provenance={}).replace('"provenance": {}',
                                                    '"provenance": {"c": ' + "[" * depth + "]" * depth + "}"))
    refused(["inspect", str(f)], "nested too deeply")
    refused(["export", str(f), "--format", "json", "--out", str(tmp_path / "o")], "nested too deeply")
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("literal,needle", [("NaN", "NaN is not finite"), ("Infinity", "Infinity is not finite"),
                                            ("1e999", "beyond the range of a float"), ("9" * 5000, "5000 digits")])
def test_non_finite_and_huge_json_numbers(tmp_path, literal, needle):
    f = tmp_path / "p.json"
    f.write_text(_policy_text(provenance={"x": "@"}).replace('"@"', literal))
    refused(["inspect", str(f), "--json"], needle)


def test_parse_json_text_depth_limit_is_exact():
    from pssim import fileio
    from pssim.fileio import parse_json_text

    assert fileio.MAX_JSON_DEPTH == MAX_JSON_DEPTH
    ok = "[" * MAX_JSON_DEPTH + "]" * MAX_JSON_DEPTH
    parse_json_text(ok, source="t")
    with pytest.raises(PssimError, match="nested too deeply"):
        parse_json_text("[" + ok + "]", source="t")


# -- policy fields: finite, in range, booleans are not numbers ----------------------------------------------------
@pytest.mark.parametrize("changes,needle", [
    ({"k": True}, "k must be a positive integer"),
    ({"m": True}, "m must be a positive odd integer"),
    ({"version": True}, "unsupported policy file version"),
    ({"k": 10**9}, "k must be a positive integer"),
    ({"dtheta_deg": True}, "dtheta_deg must be a number"),
    ({"dtheta_deg": 0.0}, "dtheta_deg must be a number in (0, 180]"),
    ({"dtheta_deg": 40.0}, "the largest turn"),
    ({"theta_th_deg": 180.0}, "theta_th_deg must be a number in [0, 180)"),
    ({"theta_th_deg": False}, "theta_th_deg must be a number"),
])
def test_policy_fields_out_of_range_or_booleans(tmp_path, changes, needle):
    f = tmp_path / "p.json"
    f.write_text(_policy_text(**changes))
    refused(["inspect", str(f)], needle)


def test_huge_h_entries_are_refused_not_shown_as_an_empty_table(tmp_path):
    H = target_seeking_H()
    H[4, :] = 1e308  # each finite, the row's sum is not: p(a|s) would be 0 everywhere
    f = tmp_path / "p.json"
    f.write_text(json.dumps({**Policy(target_seeking_H()).to_dict(), "H": H.tolist()}))
    refused(["inspect", str(f)], "H row 4 sums beyond the float range")
    with pytest.raises(ValueError, match="sums beyond"):
        Policy(H)


@pytest.mark.parametrize("value,needle", [(True, "H[2][3] = true is not a number"),
                                          ("7", 'H[2][3] = "7" is not a number'),
                                          (None, "H[2][3] = null is not a number"),
                                          ([1.0], "H[2][3] = a list is not a number")])
def test_h_entries_must_be_numbers(tmp_path, value, needle):
    d = Policy(target_seeking_H()).to_dict()
    d["H"][2][3] = value
    with pytest.raises(PolicyFileError) as exc:
        Policy.from_dict(d, source="p")
    assert needle in str(exc.value)


# -- URDF: one tree, finite numbers in range ------------------------------------------------------------------------
def _urdf(tmp_path, text, name="r.urdf") -> str:
    f = tmp_path / name
    f.write_text(text)
    return str(f)


def test_urdf_joint_whose_child_is_its_parent(tmp_path):
    text = EPUCK.replace('<child link="left_wheel"/>', '<child link="base_link"/>')
    refused(["robots", "inspect", _urdf(tmp_path, text)], "joins link 'base_link' to itself (a loop)")


def test_urdf_base_link_deleted(tmp_path):
    start = EPUCK.index('<link name="base_link">')
    end = EPUCK.index("</link>", start) + len("</link>")
    text = EPUCK[:start] + EPUCK[end:]
    refused(["robots", "inspect", _urdf(tmp_path, text)], "names parent link 'base_link', which the file does not declare")


def test_urdf_loop_and_two_parents(tmp_path):
    back = ('<joint name="back" type="fixed"><parent link="left_wheel"/><child link="base_link"/></joint></robot>')
    refused(["robots", "inspect", _urdf(tmp_path, EPUCK.replace("</robot>", back))],
            "no root link")
    twice = ('<joint name="again" type="fixed"><parent link="right_wheel"/><child link="left_wheel"/></joint></robot>')
    refused(["robots", "inspect", _urdf(tmp_path, EPUCK.replace("</robot>", twice))],
            "link 'left_wheel' is the child of two joints")
    ring = ('<link name="a"/><link name="b"/><joint name="ab" type="fixed"><parent link="a"/><child link="b"/></joint>'
            '<joint name="ba" type="fixed"><parent link="b"/><child link="a"/></joint></robot>')
    refused(["robots", "inspect", _urdf(tmp_path, EPUCK.replace("</robot>", ring))], "the joints form a loop")
    loose = '<link name="loose"/></robot>'
    refused(["robots", "inspect", _urdf(tmp_path, EPUCK.replace("</robot>", loose))], "2 root links")


@pytest.mark.parametrize("old,new,needle", [
    ('<origin xyz="0 0.0265 0.0205" rpy="0 0 0"/>', '<origin xyz="0 0.0265 0.0205" rpy="nan nan nan"/>',
     "rpy='nan nan nan' is not finite"),
    ('<origin xyz="0 0.0265 0.0205" rpy="0 0 0"/>', '<origin xyz="1e999 0.0265 0.0205" rpy="0 0 0"/>',
     "is not finite"),
    ('<origin xyz="0 0.0265 0.0205" rpy="0 0 0"/>', '<origin xyz="1e300 0.0265 0.0205" rpy="0 0 0"/>',
     "is out of range"),
    ('<origin xyz="0 0.0265 0.0205" rpy="0 0 0"/>', '<origin xyz="0 0.0265" rpy="0 0 0"/>', "must be three numbers"),
    ('<limit effort="0.01" velocity="6.2832"/>', '<limit effort="0.01" velocity="inf"/>', "is not finite"),
    ('<limit effort="0.01" velocity="6.2832"/>', '<limit effort="true" velocity="6.2832"/>', "must be one number"),
    ('<mass value="0.13"/>', '<mass value="-1"/>', "is out of range"),
    ('<cylinder radius="0.0205" length="0.004"/>', '<cylinder radius="nan" length="0.004"/>', "is not finite"),
    ('<axis xyz="0 1 0"/>', '<axis xyz="0 0 0"/>', "the axis of a moving joint cannot be zero"),
])
def test_urdf_numbers_finite_and_in_range(tmp_path, old, new, needle):
    assert old in EPUCK
    f = _urdf(tmp_path, EPUCK.replace(old, new, 1))
    refused(["robots", "inspect", f, "--json"], needle)


def test_urdf_that_is_fine_still_reads(tmp_path):
    rc, out, _ = cli("robots", "inspect", _urdf(tmp_path, EPUCK), "--json")
    assert rc == 0
    info = json.loads(out, parse_constant=lambda c: pytest.fail(f"{c} in the JSON output"))
    assert info["wheel_radius"] == pytest.approx(0.0205)


def test_urdf_size_cap_and_special_files(tmp_path, monkeypatch):
    f = _urdf(tmp_path, EPUCK)
    monkeypatch.setenv("PSSIM_MAX_URDF_BYTES", "100")
    refused(["robots", "inspect", f], "over the limit of 100 bytes (PSSIM_MAX_URDF_BYTES sets it)")
    monkeypatch.delenv("PSSIM_MAX_URDF_BYTES")
    fifo = tmp_path / "f.urdf"
    os.mkfifo(fifo)
    refused(["robots", "inspect", str(fifo)], "is a FIFO, not a regular file")


# -- option values ------------------------------------------------------------------------------------------
def test_seed_options_refuse_negative_seeds():
    from pssim.cli.common import seed_int

    import argparse
    with pytest.raises(argparse.ArgumentTypeError, match="--seed must be an integer in"):
        seed_int("--seed")("-1")
    assert seed_int("--seed")("0") == 0
    refused(["render", "--seed", "-1", "--out", "never.mp4"], "--seed must be an integer in [0, 4294967295], got -1")


def test_evaluate_refuses_a_negative_first_seed(tmp_path):
    refused(["evaluate", "--first-seed", "-5", "--seeds", "1", "--out", str(tmp_path / "o")], "--first-seed")


@pytest.mark.parametrize("size,needle", [("10x10", "--size must be from 64x48"), ("0x480", "--size must be positive"),
                                         ("99999x480", "to 7680x4320"), ("axb", "--size must look like 640x480")])
def test_render_size_too_small_or_large(tmp_path, size, needle):
    refused(["render", "--size", size, "--out", str(tmp_path / "r.mp4")], needle)
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("opt,val", [("--fps", "nan"), ("--fps", "0"), ("--every", "0"), ("--trail", "-1")])
def test_render_video_options_name_the_option(tmp_path, opt, val):
    refused(["render", opt, val, "--out", str(tmp_path / "r.mp4")], opt)


# -- the stress suite: no verdict without a check in force; resumed runs are validated -----------------------------
def _runs(values, **extra):
    from evaluation.stress.curves import FIGURES

    base = {key: 0.0 for key, _, _ in FIGURES}
    base.update({"nav_impact_speeds_m_s": [], "tipped_robots": 0, "nav_min_distance_diameters": 1.0})
    return [{**base, "seed": s, "healthy_arrived_fraction": v, **extra} for s, v in enumerate(values)]


def test_stress_with_too_few_seeds_is_inconclusive_not_tolerated():
    from evaluation.stress import analyse, summary_text
    from evaluation.stress.suite import parse_suite

    st = parse_suite({"thresholds": {"healthy_arrived": 0.9, "tipped": 0},
                      "perturbation": [{"name": "latency", "label": "percept latency",
                                        "field": "perception.latency_steps", "levels": [2, 8], "unit": "periods"}]},
                     "hand-made")
    # 2 seeds: arrival falls to 0.04 at 8 periods, nobody tips
    per_config = [_runs([1.0, 1.0]), _runs([1.0, 0.95]), _runs([0.04, 0.04])]
    rep = analyse(st, per_config, [[1, 2]], dict(st.thresholds), v=0.1, diameter=0.07)
    p = rep["perturbations"][0]
    assert rep["nominal"]["checks"]["healthy_arrived"]["outcome"] == "INCONCLUSIVE"
    assert p["outcomes"] == ["INCONCLUSIVE", "INCONCLUSIVE"] and p["curve"]["tolerated"] is None
    text = summary_text({**rep, "scenario": {"N": 8, "dt": 0.1}, "robot": {"name": "epuck"}, "seeds": [0, 1],
                         "steps": 400, "suite": {"name": "hand-made"}})
    assert "tolerates" not in text
    assert "Percept latency is INCONCLUSIVE: no check is in force" in text and "2 seeds are fewer than the 3" in text
    # a tipped robot still fails on any number of seeds
    per_config[2] = _runs([0.04, 0.04], tipped_robots=1)
    p = analyse(st, per_config, [[1, 2]], dict(st.thresholds), v=0.1, diameter=0.07)["perturbations"][0]
    assert p["outcomes"] == ["INCONCLUSIVE", "FAIL"]


def test_stress_tipped_count_alone_does_not_make_a_perturbation_tolerated():
    from evaluation.stress import analyse
    from evaluation.stress.suite import parse_suite

    st = parse_suite({"thresholds": {"healthy_arrived": 0.9, "tipped": 0},
                      "perturbation": [{"name": "loss", "label": "packet loss", "field": "perception.packet_loss",
                                        "levels": [0.2], "percent": True}]}, "hand-made")
    # 5 seeds, the arrival check undecided nominally: only the tipped count would be in force
    per_config = [_runs([0.80, 1.0, 0.85, 0.95, 0.9]), _runs([0.1] * 5)]
    p = analyse(st, per_config, [[1]], dict(st.thresholds), v=0.1, diameter=0.07)["perturbations"][0]
    assert p["outcomes"] == ["INCONCLUSIVE"] and p["curve"]["tolerated"] is None


@pytest.mark.parametrize("change,needle", [
    ({"healthy_arrived_fraction": "lots"}, "'healthy_arrived_fraction' = \"lots\" is not a number"),
    ({"healthy_arrived_fraction": math.nan}, "is not finite"),
    ({"nav_contacts_per_robot_minute": math.inf}, "is not finite"),
    ({"healthy_arrived_fraction": 1.5}, "outside [0, 1]"),
    ({"tipped_robots": True}, "is not a number"),
    ({"tipped_robots": 0.5}, "not a whole number"),
    ({"nav_impact_speeds_m_s": [0.1, "x"]}, "holds \"x\""),
    ({"seed": 7}, "says seed"),
])
def test_stress_resume_validates_run_files(tmp_path, change, needle):
    from evaluation.stress import StressError
    from evaluation.stress.runfiles import RUN_FORMAT, load_run as _load_run

    fig = {**_runs([1.0])[0], "first_arrival_time_s": 10.0, "success": 1.0, **change}
    f = tmp_path / "runs" / "c000_s0.json"
    f.parent.mkdir()
    f.write_text(json.dumps({"format": RUN_FORMAT, "key": "k", "config": 0, "seed": 0, "figures": fig}))
    with pytest.raises(StressError, match="--resume") as exc:
        _load_run(f, "k", 0, 0)
    assert needle in str(exc.value) and "delete it to run that run again" in str(exc.value)


def test_stress_resume_keeps_a_good_run_file(tmp_path):
    from evaluation.stress.runfiles import RUN_FORMAT, load_run as _load_run

    fig = {**_runs([0.5])[0], "first_arrival_time_s": 10.0, "success": 0.0, "healthy_mean_arrival_s": None}
    f = tmp_path / "c000_s0.json"
    f.write_text(json.dumps({"format": RUN_FORMAT, "key": "k", "config": 0, "seed": 0, "figures": fig}))
    assert _load_run(f, "k", 0, 0) == fig
    assert _load_run(tmp_path / "absent.json", "k", 0, 0) is None
    assert np.isfinite(_load_run(f, "k")["healthy_arrived_fraction"])
