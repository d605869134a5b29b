"""Bring your own controller (issue 26, item 3): the protocol, module:Class loading, the worked
example (examples/vicsek_controller.py) in rollouts, `pssim evaluate --controller` and `pssim render
--controller`, and one-line errors for controllers outside the protocol."""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import numpy as np
import pytest

from evaluation.experiments.controllers import CheckedController, Controller, ControllerError, load_controller
from evaluation.experiments.sweep import build_controller, controller_spec
from pssim.cli import main
from pssim.config import ScenarioConfig
from pssim.kinematic import KinematicWorld
from pssim.rollout import rollout

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = f"{ROOT / 'examples' / 'vicsek_controller.py'}:VicsekRule"


def test_the_example_follows_the_protocol_and_seeks_the_target():
    ctrl = load_controller(EXAMPLE, {"w": 1.0, "max_turn_deg": 30})
    assert isinstance(ctrl, CheckedController) and isinstance(ctrl.inner, Controller) and ctrl.m == 1
    sc = ScenarioConfig(N=10, R0=10.0, target=(40.0, 0.0), steps=200)
    res = rollout(KinematicWorld(sc), ctrl, 200, seed=3)
    assert res.path == "world" and res.summary()["arrived_fraction"] == 1.0  # pure target seeking arrives
    again = rollout(KinematicWorld(sc), load_controller(EXAMPLE, {"w": 1.0, "max_turn_deg": 30}), 200, seed=3)
    assert np.array_equal(res.polarization, again.polarization)


def test_the_example_aligns_and_bounds_its_turns():
    ctrl = load_controller(EXAMPLE, {"w": 0.0, "radius": 1e9, "max_turn_deg": 5})
    world = KinematicWorld(ScenarioConfig(N=12, steps=5))
    obs = world.reset(0)
    turns, states, actions = ctrl.decide(obs, np.random.default_rng(0), None)
    assert np.all(np.abs(turns) <= math.radians(5) + 1e-12) and np.all((0 <= states) & (states < 9))
    res = rollout(KinematicWorld(ScenarioConfig(N=12, steps=300)), ctrl, 300, seed=0)
    assert res.polarization[0] < 0.6 and res.polarization[-1] > 0.99  # everyone aligned with the global mean


def test_a_loaded_controller_travels_as_its_spec():
    ctrl = load_controller(EXAMPLE, {"w": 0.5})
    spec = controller_spec(ctrl)
    assert spec == {"kind": "custom", "spec": EXAMPLE, "kwargs": {"w": 0.5}}
    import pickle

    back = pickle.loads(pickle.dumps(ctrl))
    assert back.spec == ctrl.spec and build_controller(spec).inner.w == 0.5


class NoM:
    def decide(self, obs, rng, noise):
        return np.zeros(obs.n), np.zeros(obs.n, int), np.zeros(obs.n, int)


class BadShape:
    m = 3

    def decide(self, obs, rng, noise):
        return np.zeros(2), np.zeros(obs.n, int), np.zeros(obs.n, int)


class BadAction:
    m = 3

    def decide(self, obs, rng, noise):
        return np.zeros(obs.n), np.zeros(obs.n, int), np.full(obs.n, 3)


@pytest.mark.parametrize("cls, words", [("NoM", "integer attribute m"), ("BadShape", "turns must be"),
                                        ("BadAction", "actions must be in 0..2"), ("Missing", "has no 'Missing'")])
def test_a_controller_outside_the_protocol_is_one_line(cls, words, tmp_path, capsys):
    rc = main(["evaluate", "--controller", f"{__file__}:{cls}", "--seeds", "1", "--steps", "5", "--n", "10",
               "--out", str(tmp_path / "o"), "--no-progress"])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and words in err[0], err


def test_bad_spellings_are_one_line(tmp_path, capsys):
    for argv, words in ((["--controller", "nocolon"], "module:Class"),
                        (["--controller", "no_such_module_xyz:C"], "cannot be imported"),
                        (["--controller", EXAMPLE, "--controller-args", "[1]"], "JSON object"),
                        (["--controller", EXAMPLE, "--policy", "p.json"], "not both"),
                        (["--controller-args", "{}"], "needs --controller")):
        rc = main(["evaluate", *argv, "--out", str(tmp_path / "o"), "--no-progress"])
        err = capsys.readouterr().err.strip().splitlines()
        assert rc == 2 and len(err) == 1 and words in err[0], (argv, err)


def _per_seed(folder: Path) -> list[dict]:
    with open(folder / "per_seed.csv") as f:
        return list(csv.DictReader(f))


def test_evaluate_a_controller_from_a_file_on_two_workers_as_on_one(tmp_path, capsys):
    base = ["evaluate", "--controller", EXAMPLE, "--controller-args", '{"w": 0.6}', "--seeds", "2", "--steps",
            "150", "--n", "10", "--no-progress", "--json"]
    assert main(base + ["--out", str(tmp_path / "a")]) == 0
    s = json.loads(capsys.readouterr().out)
    assert s["controller"]["w"] == 0.6 and s["scale"]["eval_seeds"] == [1000, 1001]
    assert main(base + ["--out", str(tmp_path / "b"), "--workers", "2"]) == 0
    capsys.readouterr()
    assert _per_seed(tmp_path / "a") == _per_seed(tmp_path / "b")
    assert (tmp_path / "a" / "report.html").is_file()


def test_render_a_controller_in_the_point_world(tmp_path, capsys):
    import cv2  # noqa: F401  (declared in the video extra: a missing one fails)
    out = tmp_path / "v.avi"
    rc = main(["render", "--world", "point", "--controller", EXAMPLE, "--n", "8", "--steps", "4", "--size", "64x48",
               "--codec", "mjpg", "--out", str(out), "--json", "--no-progress"])
    info = json.loads(capsys.readouterr().out)
    assert rc == 0 and out.is_file() and info["frames"] >= 4


def test_a_module_controller_by_import_name(monkeypatch):
    monkeypatch.syspath_prepend(str(ROOT / "examples"))
    ctrl = load_controller("vicsek_controller:VicsekRule", {"noise_deg": 10})
    res = rollout(KinematicWorld(ScenarioConfig(N=8, steps=20)), ctrl, 20, seed=1)
    assert res.action_counts.tolist() == [8 * 20]
    with pytest.raises(ControllerError, match="TypeError"):
        load_controller("vicsek_controller:VicsekRule", {"nope": 1})
