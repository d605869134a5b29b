"""The command line without surprises (issue 12, item 6): help and defaults on every option,
``presets --json``, the training-size guard, the resume command on Ctrl-C, the first-run
compilation notice, and error lines in pssim's own words."""

from __future__ import annotations

import argparse
import json
import logging
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from pssim.cli import build_parser, main
from pssim.cli.common import COMPILE_NOTICE

ROOT = Path(__file__).resolve().parents[1]


# -- help texts -------------------------------------------------------------------------------
def _options(parser: argparse.ArgumentParser, path=("pssim",)):
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                yield from _options(sub, path + (name,))
        elif not isinstance(action, (argparse._HelpAction, argparse._VersionAction)):
            yield " ".join(path), action


def _problems(parser: argparse.ArgumentParser) -> list[str]:
    """Options without help, or with a default their help does not mention."""
    out = []
    for where, a in _options(parser):
        if a.help is argparse.SUPPRESS:  # deliberately hidden (refused agent options of frozen-policy commands)
            continue
        name = "/".join(a.option_strings) or a.dest
        if not (a.help or "").strip():
            out.append(f"{where} {name}: no help")
        elif a.default not in (None, False, argparse.SUPPRESS) and not (
                "default" in a.help.lower() or "%(default)" in a.help):
            out.append(f"{where} {name}: help does not state the default {a.default!r}")
    return out


def test_every_option_of_every_subcommand_has_help_and_its_default():
    parser = build_parser()
    assert sum(1 for _ in _options(parser)) > 150  # the walk reaches the nested subcommands
    assert _problems(parser) == []


def test_the_help_walk_catches_a_missing_help_and_a_missing_default():
    p = argparse.ArgumentParser(prog="x")
    sub = p.add_subparsers()
    s = sub.add_parser("go")
    s.add_argument("--fine", type=int, default=3, help="three (default %(default)s)")
    s.add_argument("--silent", action="store_true")
    s.add_argument("--seeds", type=int, default=10, help="rollout seeds")
    assert _problems(p) == ["pssim go --silent: no help", "pssim go --seeds: help does not state the default 10"]


# -- presets ----------------------------------------------------------------------------------
def test_presets_lists_names_with_descriptions(capsys):
    assert main(["presets"]) == 0
    lines = capsys.readouterr().out.splitlines()
    quick = [line for line in lines if line.split()[0] == "quick"]
    assert quick and "200 episodes" in quick[0]


def test_presets_json(capsys):
    assert main(["presets", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    by_name = {p["name"]: p for p in data["presets"]}
    assert {"paper", "quick", "validate_epuck"} <= set(by_name)
    paper = by_name["paper"]
    assert paper["description"].startswith("Kong et al.")
    assert Path(paper["path"]).is_file() and paper["sections"] == ["agent", "scenario", "training"]
    assert "robot" in by_name["validate_epuck"]["sections"]
    assert main(["presets", "quick", "--json"]) == 0
    one = json.loads(capsys.readouterr().out)
    assert one["name"] == "quick" and one["config"]["training"]["episodes"] == 200


def test_a_missing_toml_path_is_no_such_file_not_an_unknown_preset(tmp_path, capsys):
    missing = tmp_path / "mine.toml"
    assert main(["presets", str(missing)]) == 2
    err = capsys.readouterr().err
    assert err == f"pssim: error: {missing}: no such file\n"
    assert main(["train", "--preset", str(missing), "--out", str(tmp_path / "t")]) == 2
    assert "no such file" in capsys.readouterr().err
    assert main(["presets", "nope"]) == 2
    assert "unknown preset 'nope'" in capsys.readouterr().err


# -- training size guard ----------------------------------------------------------------------
def test_train_without_preset_refuses_the_paper_scale_without_yes(tmp_path, capsys):
    out = tmp_path / "t"
    assert main(["train", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("pssim: error: this training (the default preset paper)")
    assert "30 runs x 5000 episodes x 10000 steps x N = 50" in err and "5.2 h" in err and "--yes" in err
    assert not out.exists()  # refused before anything was written
    # more workers shorten the estimate; a big explicit preset run is refused the same way
    assert main(["train", "--preset", "quick", "--episodes", "100000", "--workers", "2", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "--preset quick" in err and "2 worker(s)" in err and "62 min" in err


def test_the_size_guard_passes_small_runs_and_yes():
    from pssim.cli.train import TRAIN_CONFIRM_SECONDS, check_training_size, training_estimate
    from pssim.config import load_preset

    quick, paper = load_preset("quick"), load_preset("paper")
    assert training_estimate(quick, 1) == (6e7, 15.0)
    assert training_estimate(paper, 1)[1] > TRAIN_CONFIRM_SECONDS
    check_training_size(quick, argparse.Namespace(workers=1, yes=False, preset="quick"))
    check_training_size(paper, argparse.Namespace(workers=1, yes=True, preset=None))
    with pytest.raises(Exception, match="add --yes"):
        check_training_size(paper, argparse.Namespace(workers=1, yes=False, preset=None))


# -- Ctrl-C -----------------------------------------------------------------------------------
def test_ctrl_c_prints_the_exact_resume_command(tmp_path):
    out = tmp_path / "my run"  # a space: the command must quote it
    proc = subprocess.Popen([sys.executable, "-m", "pssim", "train", "--preset", "quick", "--runs", "1",
                             "--episodes", "100000", "--steps", "200", "--n", "10", "--no-progress",
                             "--out", str(out)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            cwd=ROOT)
    deadline = time.time() + 120
    log = out / "run_000" / "log.csv"
    while time.time() < deadline and proc.poll() is None:  # episodes are being logged: training is under way
        if log.exists() and log.stat().st_size > 200:
            break
        time.sleep(0.2)
    if proc.poll() is not None:
        raise AssertionError(f"training ended before the interrupt: {proc.communicate()[1][-2000:]}")
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert "Traceback" not in err, err
    assert err.splitlines()[-1] == f"pssim: interrupted; resume with: pssim train --resume --out '{out}'"


def test_interrupt_hint_names_only_training():
    from pssim.cli import _resume_hint

    ns = argparse.Namespace
    assert _resume_hint(ns(command="evaluate", out="x")) == ""
    assert _resume_hint(ns(command="train", out="d", workers=1, scheduler=None)) == \
        "; resume with: pssim train --resume --out d"
    assert _resume_hint(ns(command="train", out="d", workers=4, scheduler=None)).endswith("--out d --workers 4")


# -- first-run compilation notice -------------------------------------------------------------
@pytest.mark.slow  # 26 s: compiles every kernel in a cold cache (CI's 10-minute budget); the cold-cache
# one-line errors below still run there
def test_the_compilation_notice_appears_only_with_a_cold_cache(tmp_path):
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "numba")}

    def evaluate(name):
        return subprocess.run([sys.executable, "-m", "pssim", "evaluate", "--seeds", "1", "--steps", "5",
                               "--n", "10", "--no-progress", "--out", str(tmp_path / name)],
                              capture_output=True, text=True, env=env, cwd=ROOT, timeout=300)

    cold = evaluate("a")
    assert cold.returncode == 0, cold.stderr
    assert cold.stderr.splitlines()[0] == COMPILE_NOTICE
    assert any((tmp_path / "numba").rglob("*.nbi"))  # numba cached what it compiled
    warm = evaluate("b")
    assert warm.returncode == 0, warm.stderr
    assert COMPILE_NOTICE not in warm.stderr
    presets = subprocess.run([sys.executable, "-m", "pssim", "presets"], capture_output=True, text=True,
                             env={**env, "NUMBA_CACHE_DIR": str(tmp_path / "other")}, cwd=ROOT)
    assert COMPILE_NOTICE not in presets.stderr  # commands that compile nothing say nothing


@pytest.mark.parametrize("argv", [["experiment", "weights", "--pairs", "1,0"], ["experiment", "vicsek", "--w", "2"],
                                  ["experiment", "queue", "--n", "5"]])
def test_bad_input_with_a_cold_cache_is_still_one_line(tmp_path, argv):
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "numba")}
    res = subprocess.run([sys.executable, "-m", "pssim", *argv, "--out", str(tmp_path / "x")],
                         capture_output=True, text=True, env=env, cwd=ROOT, timeout=300)
    assert res.returncode == 2
    assert res.stderr.strip().startswith("pssim: error:") and "\n" not in res.stderr.strip(), res.stderr


# -- errors in pssim's words ------------------------------------------------------------------
def test_a_bad_policy_value_is_shown_as_a_number_not_a_numpy_repr(tmp_path, capsys):
    from pssim.policy import default_policy_path

    data = json.loads(default_policy_path().read_text())
    data["H"][0][0] = -1.0
    bad = tmp_path / "p.json"
    bad.write_text(json.dumps(data))
    assert main(["inspect", str(bad)]) == 2
    err = capsys.readouterr().err
    assert err == f"pssim: error: {bad}: H[0][0] = -1 is not positive (edge weights must be > 0)\n"


def _one_wheel_with_a_stray_link(tmp_path: Path) -> Path:
    sys.path.insert(0, str(Path(__file__).parent))
    from robot_urdfs import inertial, robot, wheel, write

    return write(tmp_path, "one.urdf", robot(wheel("w", 0.03), f'<link name="stray">{inertial()}</link>'))


def test_the_one_wheel_fixture_makes_yourdfpy_warn(tmp_path, caplog):
    """The fixture below is worth testing: loaded bare, yourdfpy logs a WARNING for it."""
    import yourdfpy

    path = _one_wheel_with_a_stray_link(tmp_path)
    with caplog.at_level(logging.WARNING, logger="yourdfpy"):
        yourdfpy.URDF.load(str(path), load_meshes=False, build_collision_scene_graph=False)
    assert any(r.name.startswith("yourdfpy") and r.levelno == logging.WARNING for r in caplog.records)


def test_a_one_wheel_urdf_gives_one_line_without_library_log_lines(tmp_path):
    path = _one_wheel_with_a_stray_link(tmp_path)
    res = subprocess.run([sys.executable, "-m", "pssim", "robots", "inspect", str(path)], capture_output=True,
                         text=True, cwd=ROOT)
    assert res.returncode == 2
    # the stray link that makes yourdfpy log a warning is now refused by pssim's own tree check,
    # in one line of its own words (no library log line before it)
    assert res.stderr.splitlines() == ["pssim: error: one.urdf: 2 root links ('base_link', 'stray'): every link but "
                                       "the root must be a joint's child (connect or remove the others)"], res.stderr


def test_the_billion_laughs_urdf_is_refused_in_pssims_words(tmp_path, capsys):
    ents = "".join(f'<!ENTITY lol{i} "{("&lol%s;" % (i - 1 if i > 1 else "")) * 10}">' for i in range(1, 10))
    bomb = tmp_path / "lol.urdf"
    bomb.write_text(f'<?xml version="1.0"?>\n<!DOCTYPE lolz [<!ENTITY lol "lol">{ents}]>\n'
                    '<robot name="&lol9;"><link name="base_link"/></robot>\n')
    assert main(["robots", "inspect", str(bomb)]) == 2
    err = capsys.readouterr().err
    assert err == (f"pssim: error: {bomb}: refusing an untrusted URDF that declares XML entities "
                   "(entity expansion is disabled)\n")


@pytest.mark.parametrize("args", [["robots", "inspect", "epuck", "--dt", "-1"], ["robots", "list", "--dt", "0"],
                                  ["robots", "inspect", "epuck", "--speed", "-0.1"],
                                  ["robots", "inspect", "epuck", "--track", "0"]])
def test_robot_periods_speeds_and_lengths_must_be_positive(args, capsys):
    from pssim.cli import main as cli_main

    with pytest.raises(SystemExit) as exc:
        cli_main(args)
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "must be a finite number > 0" in err[0]
