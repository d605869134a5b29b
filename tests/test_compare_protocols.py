"""`pssim reproduce compare`: two protocols' per-run figures (evaluation/reproduce/compare.py).

The p-values are pinned to scipy.stats' on fixed samples (scipy 1.17.1, computed 2026-12-22:
mannwhitneyu(method="asymptotic"), ks_2samp's exact method), so a wrong rank, tie correction or
path count fails here without scipy installed.
"""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest

from evaluation.reproduce.compare import compare_per_run, holm, ks_p, mann_whitney_p
from pssim.cli import main

A = np.round(np.random.default_rng(1).normal(0.0, 1.0, 30), 1)
B = np.round(np.random.default_rng(2).normal(0.5, 1.0, 28), 1)


def test_mann_whitney_and_ks_equal_scipy_on_fixed_samples():
    assert mann_whitney_p(A, B) == pytest.approx(0.012956331391921545, rel=1e-9)
    assert ks_p(A, B) == pytest.approx(0.02920220883960449, rel=1e-9)
    assert mann_whitney_p(A, A) == pytest.approx(1.0) and ks_p(A, A) == 1.0
    assert mann_whitney_p([0.0] * 5, [1.0] * 5) == pytest.approx(0.003976751709788651, rel=1e-9)
    assert ks_p([0.0] * 5, [1.0] * 5) == pytest.approx(0.007936507936507936, rel=1e-9)
    assert mann_whitney_p([3.0] * 4, [3.0] * 6) == 1.0  # every value tied


def test_ks_large_samples_take_the_asymptotic_form_close_to_the_exact_value():
    """Above 40,000 = n1 n2 the Kolmogorov distribution with Stephens' correction replaces the path
    count: on 210 x 200 samples it is within 0.002 of scipy's exact 0.0396 (without the correction
    0.045); at 200 x 200 the exact count equals scipy's."""
    a = np.random.default_rng(11).normal(0, 1, 210)
    b = np.random.default_rng(12).normal(0.2, 1, 200)
    assert abs(ks_p(a, b) - 0.03959219869642856) < 0.002
    assert ks_p(a[:200], b) == pytest.approx(0.052139087188847716, rel=1e-9)


def test_the_tests_see_a_shift_and_not_its_absence():
    rng = np.random.default_rng(7)
    a, b = rng.normal(0, 1, 30), rng.normal(0, 1, 30)
    assert mann_whitney_p(a, b) > 0.05 and ks_p(a, b) > 0.05
    assert mann_whitney_p(a, b + 1.5) < 1e-4 and ks_p(a, b + 1.5) < 1e-4


def test_holm_adjusts_step_down():
    assert holm([0.01, 0.04, 0.03]) == pytest.approx([0.03, 0.06, 0.06])
    assert holm([0.5]) == [0.5]


def _write(path, rows):
    path.mkdir(parents=True)
    with (path / "per_run.csv").open("w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)


def test_compare_flags_the_shifted_figure_only(tmp_path, capsys):
    rng = np.random.default_rng(3)
    ref = [{"run": i, "entropy": rng.normal(0.6, 0.05), "score": rng.normal(2, 0.1),
            "first_arrival": "" if i == 0 else rng.normal(4000, 100)} for i in range(30)]
    other = [{"run": i, "entropy": rng.normal(0.75, 0.05), "score": rng.normal(2, 0.1),
              "first_arrival": rng.normal(4000, 100)} for i in range(30)]
    _write(tmp_path / "a", ref)
    _write(tmp_path / "b", other)
    rows = {r["figure"]: r for r in compare_per_run(tmp_path / "a", tmp_path / "b")}
    assert set(rows) == {"entropy", "score", "first_arrival"}  # "run" is not a figure
    assert rows["entropy"]["differs"] and not rows["score"]["differs"]
    assert rows["first_arrival"]["runs"] == (29, 30)  # the run without an arrival left out
    assert main(["reproduce", "compare", str(tmp_path / "a"), str(tmp_path / "b"), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["differ"] == ["entropy"]


def test_compare_bad_input_is_one_line(tmp_path, capsys):
    (tmp_path / "empty").mkdir()
    assert main(["reproduce", "compare", str(tmp_path / "empty"), str(tmp_path / "empty")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("pssim: error: no per_run.csv") and "\n" not in err
    for bad in ("0", "1", "2", "nan", "x"):  # the family-wise level must lie in (0, 1)
        with pytest.raises(SystemExit) as exc:
            main(["reproduce", "compare", str(tmp_path / "empty"), str(tmp_path / "empty"), "--alpha", bad])
        assert exc.value.code == 2
        err = capsys.readouterr().err.strip().splitlines()[-1]
        assert "--alpha must be a number" in err, err


def test_a_closed_pipe_is_not_a_traceback(tmp_path):
    """`pssim ... | head -1`: the reader closes the pipe; pssim stops quietly (exit 141, as Unix
    tools do), with no traceback."""
    import subprocess
    import sys

    rows = [{"run": i, **{f"figure_{j}": 0.1 * i + j for j in range(1500)}} for i in range(10)]
    _write(tmp_path / "a", rows)  # about 120 KB of table: more than a pipe holds, so the write fails
    cmd = (f"{sys.executable} -m pssim reproduce compare {tmp_path / 'a'} {tmp_path / 'a'} | head -c 10 > /dev/null; "
           "echo ${PIPESTATUS[0]} >&2")
    res = subprocess.run(["bash", "-c", cmd], capture_output=True, text=True, timeout=120)
    assert "Traceback" not in res.stderr and "BrokenPipe" not in res.stderr, res.stderr
    assert res.stderr.strip().splitlines()[-1] == "141", res.stderr
