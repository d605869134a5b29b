"""One name per concept on the command line (issue 26, item 1): each old spelling still works, means
what the new one means and warns on stderr; the new one does not warn; --workers and --first-seed
default alike on every command; reproduce report and publish take --json; the demo names report.html."""

from __future__ import annotations

import argparse
import json

import pytest

from pssim.cli import build_parser, main
from pssim.cli.common import (AUTO_WORKERS_MAX, DEFAULT_FIRST_SEED, DEFAULT_WORKERS, DEPRECATED_SPELLINGS,
                              auto_workers)

# (old argv, new argv, dest, value): the same namespace value either way
RENAMES = [
    (["render", "--out", "a.mp4", "--world", "kinematic"], ["render", "--out", "a.mp4", "--world", "point"],
     "world", "point"),
    (["validate", "--out", "o", "--motor-force", "0.5"], ["validate", "--out", "o", "--max-effort", "0.5"],
     "max_effort", 0.5),
    (["train", "--out", "o", "--robot-speed", "0.2"], ["train", "--out", "o", "--speed", "0.2"], "speed", 0.2),
    (["train", "--out", "o", "--robot-period", "0.05"], ["train", "--out", "o", "--dt", "0.05"], "dt", 0.05),
]


@pytest.mark.parametrize("old, new, dest, value", RENAMES, ids=[r[0][-2] + " " + r[0][-1] for r in RENAMES])
def test_an_old_spelling_works_and_warns_the_new_one_is_silent(old, new, dest, value, capsys):
    parser = build_parser()
    a = parser.parse_args(old)
    err = capsys.readouterr().err
    assert getattr(a, dest) == value
    assert "deprecated" in err and old[-2].split()[0] in err and new[-2] in err, err
    b = parser.parse_args(new)
    assert getattr(b, dest) == value
    assert capsys.readouterr().err == ""


def test_every_deprecated_spelling_is_tested_here():
    tested = {(r[0][0], r[0][-2]) for r in RENAMES}
    assert {(cmd, old.split()[0]) for cmd, old, _ in DEPRECATED_SPELLINGS} == tested


def test_a_deprecated_alias_keeps_the_new_option_default(capsys):
    a = build_parser().parse_args(["train", "--out", "o"])
    assert (a.speed, a.dt, a.world) == (0.1, 0.1, "point")
    assert capsys.readouterr().err == ""


def test_old_world_name_renders_the_point_world(tmp_path, capsys):
    """End to end: --world kinematic still writes the point-agent video."""
    import cv2  # noqa: F401  (declared in the video extra: a missing one fails)
    out = tmp_path / "run.avi"
    rc = main(["render", "--world", "kinematic", "--n", "10", "--steps", "3", "--size", "64x48", "--out", str(out),
               "--codec", "mjpg", "--json", "--no-progress"])
    cap = capsys.readouterr()
    assert rc == 0 and out.is_file()
    assert "--world kinematic is deprecated" in cap.err
    assert json.loads(cap.out.strip().splitlines()[-1])["frames"] >= 1


def _options(parser, path=()):
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                yield from _options(sub, path + (name,))
        else:
            yield " ".join(path), action


def test_workers_and_first_seed_default_alike_everywhere():
    seen = {"--workers": [], "--first-seed": []}
    for where, a in _options(build_parser()):
        for opt in seen:
            if opt in a.option_strings:
                seen[opt].append((where, a.default))
    assert len(seen["--workers"]) >= 10 and len(seen["--first-seed"]) >= 2
    assert {d for _, d in seen["--workers"]} == {DEFAULT_WORKERS}, seen["--workers"]
    assert {d for _, d in seen["--first-seed"]} == {DEFAULT_FIRST_SEED}, seen["--first-seed"]


def test_workers_auto_is_the_cpu_count_capped():
    a = build_parser().parse_args(["validate", "--out", "o", "--workers", "auto"])
    assert a.workers == auto_workers() and 1 <= a.workers <= AUTO_WORKERS_MAX


def test_every_reporting_command_takes_json():
    """Commands that print results: each has --json (list kept in step with the README's promise)."""
    no_json = []
    parser = build_parser()

    def walk(p, path):
        subs = [a for a in p._actions if isinstance(a, argparse._SubParsersAction)]
        if not subs:
            if not any("--json" in a.option_strings for a in p._actions):
                no_json.append(" ".join(path))
            return
        for name, sub in subs[0].choices.items():
            walk(sub, path + (name,))

    walk(parser, ())
    assert no_json == [], no_json


def test_reproduce_publish_and_report_print_json(tmp_path, monkeypatch, capsys):
    import evaluation.reproduce.protocol as protocol
    import evaluation.reproduce.report as report

    monkeypatch.setattr(protocol, "publish", lambda src, to, earlier=None: [str(tmp_path / "to" / "protocol.json")])
    assert main(["reproduce", "publish", "--protocol", str(tmp_path), "--to", str(tmp_path / "to"), "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["files"] == [str(tmp_path / "to" / "protocol.json")] and d["to"] == str(tmp_path / "to")
    monkeypatch.setattr(report, "build_report", lambda *a, **k: "# REPRODUCTION\n")
    out = tmp_path / "R.md"
    assert main(["reproduce", "report", "--calibration", str(tmp_path), "--out", str(out), "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["out"] == str(out) and d["inputs"] == {"calibration": str(tmp_path)}


def test_demo_console_output_names_report_html():
    from evaluation.demo import format_summary

    s = {"folder": "d", "wall_seconds": 1.0, "n": 2, "robot": "epuck", "steps": 3, "seconds_simulated": 0.3,
         "renderer": "tiny", "renderer_reason": "test", "video_run": {}, "twin_run": {},
         "files": {"pybullet_video": "d/pybullet.mp4", "html": "d/validation/report.html"},
         "validation": {"seeds": [0], "outcome": "INCONCLUSIVE", "passed": False, "verdicts": []}}
    text = format_summary(s)
    assert "d/validation/report.html" in text.splitlines()[1]
