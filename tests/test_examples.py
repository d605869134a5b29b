"""The tutorial and the API reference (issue 26, item 5): examples/tutorial.py trains, evaluates,
validates on a robot and exports at a small size; pdoc builds the API reference from the docstrings."""

from __future__ import annotations

import importlib.util
import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _load(name: str):
    spec = importlib.util.spec_from_file_location(f"example_{name}", ROOT / "examples" / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_the_tutorial_trains_evaluates_validates_and_exports(tmp_path, capsys):
    res = _load("tutorial").main(["--out", str(tmp_path), "--small"])
    out = capsys.readouterr().out
    assert [ln[:2] for ln in out.splitlines() if ln[:2] in ("1.", "2.", "3.", "4.")] == ["1.", "2.", "3.", "4."]
    assert (tmp_path / "train" / "run_000" / "policy.json").is_file()
    assert (tmp_path / "evaluate").is_dir() and 0.0 <= res["success_rate"] <= 1.0
    if importlib.util.find_spec("pybullet"):
        assert res["validation"] in ("PASS", "FAIL", "INCONCLUSIVE")
        assert (tmp_path / "validate" / "validation.md").is_file()
    header = tmp_path / "export" / "pssim_policy.h"
    assert header.is_file() and "pssim_action" in header.read_text()
    assert json.loads((tmp_path / "tutorial.json").read_text())["export"]


def test_the_api_reference_builds_from_the_docstrings(tmp_path):
    import pdoc  # noqa: F401  (declared in the docs extra: a missing one fails)
    r = subprocess.run([sys.executable, "-m", "pdoc", "-o", str(tmp_path), "pssim.envs", "evaluation.experiments"],
                       capture_output=True, text=True, timeout=300, cwd=ROOT)
    assert r.returncode == 0, r.stderr
    envs = (tmp_path / "pssim" / "envs.html").read_text()
    assert "SwarmVectorEnv" in envs
    exp = (tmp_path / "evaluation" / "experiments.html").read_text()
    assert "run_sweep" in exp and "load_controller" in exp
