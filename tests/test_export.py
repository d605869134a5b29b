"""``pssim export``: the C header compiled with the system C compiler picks the same state and action as
Python for the same angles and random numbers; the integer draw against the float draw; CSV and JSON.

The C side is a small program that reads lines ``theta_n theta_t state u32`` (angles as C99 hex
floats, so float32 values travel exactly) and prints ``pssim_state(theta_n, theta_t)`` and
``pssim_action(state, u32)``. Every comparison runs 10,000 cases: random ones plus the boundary
cases that matter (each threshold T and T - 1, 0 and UINT32_MAX; the float32 percept threshold
and its float32 neighbours), so a threshold off by one is caught (the planted-error tests).
"""
import csv
import json
import math
import shutil
import subprocess
import sys
from fractions import Fraction

from pathlib import Path

import numpy as np
import pytest

from pssim.cli import main
from pssim.export import (FILENAMES, ExportError, c_header, export_policy, integer_action,
                          integer_thresholds)
from pssim.model import sample_actions
from pssim.model.percept import bin_angle
from pssim.policy import Policy, load_policy

CC = shutil.which("cc") or shutil.which("gcc")
needs_cc = pytest.mark.skipif(CC is None, reason="no C compiler (cc or gcc) on PATH")
CFLAGS = ["-std=c99", "-O1", "-Wall", "-Wextra", "-Wpedantic", "-Werror"]
N_CASES = 10_000

STEP_PROGRAM = r"""
#include <stdio.h>
#include <stdlib.h>
#include "pssim_policy.h"
int main(void)
{
    char line[256];
    while (fgets(line, sizeof line, stdin)) {
        char *p = line, *end;
        float tn = strtof(p, &end); p = end;
        float tt = strtof(p, &end); p = end;
        long s = strtol(p, &end, 10); p = end;
        unsigned long long u = strtoull(p, &end, 10);
        printf("%d %d\n", pssim_state(tn, tt), pssim_action((int)s, (uint32_t)u));
    }
    return 0;
}
"""

ACTION_ONLY_PROGRAM = r"""
#include <stdio.h>
#include <stdlib.h>
#include "pssim_policy.h"
int main(void)
{
    char line[128];
    while (fgets(line, sizeof line, stdin)) {
        char *end;
        long s = strtol(line, &end, 10);
        unsigned long long u = strtoull(end, &end, 10);
        printf("%d\n", pssim_action((int)s, (uint32_t)u));
    }
    return 0;
}
"""


def random_policy(m: int = 5, theta_th_deg: float | None = None, seed: int = 7) -> Policy:
    """A random m-action policy with extreme rows; theta_th chosen so its float32 rounds *above* float64."""
    rng = np.random.default_rng(seed)
    H = rng.lognormal(0.0, 2.0, size=(9, m))
    H[3] = 1.0                                           # uniform row
    H[7, :] = 1e-3
    H[7, m // 2] = 50.0                                  # nearly deterministic
    H[8, 0], H[8, 1:] = 1e12, 1e-3                       # first threshold saturates at UINT32_MAX
    if theta_th_deg is None:
        theta_th_deg = next(d for d in np.arange(7.0, 30.0, 0.5)
                            if float(np.float32(math.radians(d))) > math.radians(d))
    return Policy(H, k=4, dtheta_deg=7.5, theta_th_deg=float(theta_th_deg), provenance={"command": "test */ x"})


def compile_header(tmp_path, header: str, program: str = STEP_PROGRAM, extra=(), name="step"):
    d = tmp_path / name
    d.mkdir()
    (d / "pssim_policy.h").write_text(header)
    (d / "main.c").write_text(program)
    exe = d / "main"
    proc = subprocess.run([CC, *CFLAGS, *extra, "-I", str(d), str(d / "main.c"), "-o", str(exe)],
                          capture_output=True, text=True, timeout=60)
    return exe, proc


def build(tmp_path, header: str, name="step"):
    exe, proc = compile_header(tmp_path, header, name=name)
    assert proc.returncode == 0, proc.stderr
    return exe


def make_cases(policy: Policy, n: int = N_CASES, seed: int = 0):
    """Angles (float32), states and u32: boundary cases first, random ones after, n in all."""
    rng = np.random.default_rng(seed)
    T = integer_thresholds(policy.H)
    th32 = np.float32(math.radians(policy.theta_th_deg))
    edge_angles = []
    for v in (th32, -th32):
        edge_angles += [v, np.nextafter(v, np.float32(np.inf)), np.nextafter(v, np.float32(-np.inf))]
    edge_angles += [np.float32(0.0), np.float32(np.pi), np.float32(-np.pi)]
    edge_angles = np.array(edge_angles, dtype=np.float32)
    edge_s, edge_u = [], []
    for s in range(9):
        for a in range(policy.m):
            for u in (int(T[s, a]) - 1, int(T[s, a])):
                edge_s.append(s)
                edge_u.append(max(u, 0))
        edge_s += [s, s]
        edge_u += [0, 2**32 - 1]
    pairs = np.array(np.meshgrid(edge_angles, edge_angles)).reshape(2, -1).T  # every edge with every edge
    k = len(pairs)
    tn = rng.uniform(-np.pi, np.pi, n).astype(np.float32)
    tt = rng.uniform(-np.pi, np.pi, n).astype(np.float32)
    tn[:k], tt[:k] = pairs[:, 0], pairs[:, 1]
    states = rng.integers(0, 9, n)
    u32 = rng.integers(0, 2**32, n, dtype=np.uint64)
    states[:len(edge_s)] = edge_s
    u32[:len(edge_u)] = edge_u
    return tn, tt, states, u32


def run_c(exe, tn, tt, states, u32):
    lines = "".join(f"{float(a).hex()} {float(b).hex()} {int(s)} {int(u)}\n"
                    for a, b, s, u in zip(tn, tt, states, u32))
    proc = subprocess.run([str(exe)], input=lines, capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr
    out = np.array([ln.split() for ln in proc.stdout.splitlines()], dtype=np.int64)
    assert out.shape == (len(tn), 2)
    return out[:, 0], out[:, 1]


def python_states(policy: Policy, tn, tt):
    """pssim's binning (float64 angles against the float64 threshold, docs/model.md section 2)."""
    th = math.radians(policy.theta_th_deg)
    return 3 * bin_angle(tn.astype(np.float64), th) + bin_angle(tt.astype(np.float64), th)


def expected_percept_disagreements(policy: Policy, tn, tt):
    """Where float32 C and float64 pssim may differ: an angle exactly on the float32 threshold, when that
    rounds above the float64 one (then C says aligned, pssim left or right)."""
    th64 = math.radians(policy.theta_th_deg)
    th32 = float(np.float32(th64))
    if th32 <= th64:
        return np.zeros(len(tn), bool)
    return (np.abs(tn.astype(np.float64)) == th32) | (np.abs(tt.astype(np.float64)) == th32)


# -- the C header against Python ----------------------------------------------------------------
@needs_cc
@pytest.mark.parametrize("which", ["shipped", "random_m5"])
def test_c_header_matches_python(tmp_path, which):
    policy = load_policy() if which == "shipped" else random_policy()
    exe = build(tmp_path, c_header(policy, source=which))
    tn, tt, states, u32 = make_cases(policy)
    c_state, c_action = run_c(exe, tn, tt, states, u32)

    T = integer_thresholds(policy.H)
    py_action = integer_action(T, states, u32)
    assert np.array_equal(c_action, py_action), np.flatnonzero(c_action != py_action)[:10]
    assert set(np.unique(c_action)) <= set(range(policy.m))

    py_state = python_states(policy, tn, tt)
    differ = c_state != py_state
    expected = expected_percept_disagreements(policy, tn, tt)
    assert np.array_equal(differ, expected), (np.flatnonzero(differ)[:10], np.flatnonzero(expected)[:10])
    th64 = math.radians(policy.theta_th_deg)
    if float(np.float32(th64)) <= th64:  # the float32 threshold rounds below: no case may differ
        assert not differ.any()
    else:                           # it rounds above (random_m5 is chosen so): exactly the on-threshold cases differ
        assert differ.sum() > 0
        th32 = float(np.float32(math.radians(policy.theta_th_deg)))
        assert np.all((np.abs(tn[differ]) == th32) | (np.abs(tt[differ]) == th32))


@needs_cc
def test_planted_table_error_is_caught(tmp_path):
    """A single threshold one too high must make the comparison fail, at exactly the planted case."""
    policy = load_policy()
    T = integer_thresholds(policy.H)
    bad = T.copy()
    s0, a0 = 2, 4
    bad[s0, a0] += 1
    exe = build(tmp_path, c_header(policy, thresholds=bad))
    tn, tt, states, u32 = make_cases(policy)
    _, c_action = run_c(exe, tn, tt, states, u32)
    wrong = np.flatnonzero(c_action != integer_action(T, states, u32))
    assert len(wrong) >= 1
    assert np.all(states[wrong] == s0) and np.all(u32[wrong] == T[s0, a0])


@needs_cc
def test_planted_percept_threshold_error_is_caught(tmp_path):
    """The percept threshold moved up by one float32 step must make the state comparison fail
    (on a 10 deg threshold, whose float32 value rounds below: before the move no case differs)."""
    shipped = load_policy()
    policy = Policy(shipped.H, k=shipped.k, dtheta_deg=shipped.dtheta_deg, theta_th_deg=10.0)
    header = c_header(policy)
    th32 = np.float32(math.radians(policy.theta_th_deg))
    line = next(ln for ln in header.splitlines() if ln.startswith("#define PSSIM_THETA_TH_RAD "))
    moved = np.nextafter(th32, np.float32(np.inf))
    header = header.replace(line, f"#define PSSIM_THETA_TH_RAD {float(moved).hex()}f")
    exe = build(tmp_path, header)
    tn, tt, states, u32 = make_cases(policy)
    c_state, _ = run_c(exe, tn, tt, states, u32)
    differ = c_state != python_states(policy, tn, tt)
    assert differ.any()
    assert np.all((np.abs(tn[differ]) == moved) | (np.abs(tt[differ]) == moved))


@needs_cc
def test_action_path_needs_no_floating_point(tmp_path):
    """pssim_action compiles without floating-point registers; pssim_state does not (the check has teeth)."""
    header = c_header(load_policy())
    exe, proc = compile_header(tmp_path, header, ACTION_ONLY_PROGRAM, ("-DPSSIM_NO_FLOAT", "-mgeneral-regs-only"),
                               name="int")
    if proc.returncode != 0 and ("general-regs-only" in proc.stderr and "unrecognized" in proc.stderr
                                 or "unknown argument" in proc.stderr):
        pytest.skip(f"{CC} has no -mgeneral-regs-only on this machine")
    assert proc.returncode == 0, proc.stderr
    out = subprocess.run([str(exe)], input="2 0\n2 4294967295\n9 5\n", capture_output=True, text=True).stdout
    assert out.split() == [str(integer_action(integer_thresholds(load_policy().H), 2, 0)), "14", "-1"]
    _, proc = compile_header(tmp_path, header, STEP_PROGRAM, ("-mgeneral-regs-only",), name="float")
    assert proc.returncode != 0


def test_header_documents_itself():
    # the needles are the previous default's (k 7, 5 deg steps, 10 deg threshold), kept in docs/results
    policy = load_policy(Path(__file__).resolve().parents[1] / "docs" / "results" /
                         "previous_default_policy_cos_before_run6.json")
    text = c_header(policy, source="shipped default")
    for needle in ("PSSIM_M 15", "PSSIM_K 7", "PSSIM_THETA_TH_RAD 0.17453292f", "neighbours right / target left",
                   "floor(2^32", "UINT32_MAX", "pssim_state(float theta_n, float theta_t)",
                   "pssim_action(int state, uint32_t u)", "source: shipped default",
                   policy.provenance["command"], "{-35, -30, -25", "{-611, -524"):
        assert needle in text, needle
    assert c_header(policy, source="shipped default") == text               # reproducible
    weird = c_header(random_policy())
    assert "test * / x" in weird and weird.count("*/") == weird.count("/*")  # a comment end cannot escape
    assert "rounded to whole degrees" in weird                               # 7.5 deg steps


# -- the integer scheme against pssim's float draw ------------------------------------------------
@pytest.mark.parametrize("which", ["shipped", "random_m5"])
def test_integer_draw_against_float_draw(which):
    """u32 = floor(u * 2^32): the same action as sample_actions over 10,000 random draws (0 disagreements:
    the chance is below (m-1) 2^-32 per draw); the differences live only in one integer step below a
    threshold, where the integer draw takes the later action (planted there, they all show)."""
    policy = load_policy() if which == "shipped" else random_policy()
    H, m = policy.H, policy.m
    T = integer_thresholds(H)
    rng = np.random.default_rng(1)
    states = rng.integers(0, 9, N_CASES)
    u = rng.random(N_CASES)
    u32 = np.floor(u * 2.0**32).astype(np.uint64)
    a_float = sample_actions(H, states, u)
    a_int = integer_action(T, states, u32)
    assert int(np.sum(a_float != a_int)) == 0

    # plant u inside [T, x) for every threshold x = 2^32 c[s,a] / C[s] that is not an integer
    cum = np.cumsum(H, axis=1)
    ps, pu, pa = [], [], []
    for s in range(9):
        for a in range(m - 1):
            x = Fraction(float(cum[s, a])) * 2**32 / Fraction(float(cum[s, -1]))
            if x - int(T[s, a]) > Fraction(1, 10_000) and x < 2**32 - 1:
                ps.append(s)
                pu.append(float((int(T[s, a]) + (x - int(T[s, a])) / 2) / 2**32))
                pa.append(a)
    ps, pu = np.array(ps), np.array(pu)
    pf = sample_actions(H, ps, pu)
    pi = integer_action(T, ps, np.floor(pu * 2.0**32).astype(np.uint64))
    assert len(ps) > 0 and np.all(pf == pa)
    assert np.all(pi > pf)                              # every planted case disagrees, integer later
    # and the rule holds in general: never earlier, later only on the float action's threshold step
    allu = np.concatenate([u, pu])
    alls = np.concatenate([states, ps])
    af, ai = sample_actions(H, alls, allu), integer_action(T, alls, np.floor(allu * 2.0**32).astype(np.uint64))
    assert np.all(ai >= af)
    d = ai != af
    assert np.all(np.floor(allu[d] * 2.0**32).astype(np.uint64) == T[alls[d], af[d]])


@pytest.mark.parametrize("which", ["shipped", "random_m5"])
def test_integer_probabilities(which):
    policy = load_policy() if which == "shipped" else random_policy()
    T = integer_thresholds(policy.H).astype(np.float64)
    full = np.concatenate([np.zeros((9, 1)), T[:, :-1], np.full((9, 1), 2.0**32)], axis=1)
    p_int = np.diff(full, axis=1) / 2.0**32
    assert np.all(p_int >= 0) and np.allclose(p_int.sum(axis=1), 1.0)
    assert np.max(np.abs(p_int - policy.probabilities())) <= 2.0**-32 + 1e-15
    assert integer_thresholds(policy.H).dtype == np.uint32 and np.all(T[:, -1] == 2**32 - 1)


def test_integer_action_is_the_smallest_a_with_u_below_threshold():
    T = np.array([[10, 20, 20, 30, 2**32 - 1]] * 9, dtype=np.uint32)
    assert [integer_action(T, 0, u) for u in (0, 9, 10, 19, 20, 29, 30, 2**32 - 1)] == [0, 0, 1, 1, 3, 3, 4, 4]
    assert integer_action(T, [0, 1], [9, 30]).tolist() == [0, 4]


# -- files and the command line -------------------------------------------------------------------
def test_csv_and_json_parse_back(tmp_path):
    policy = random_policy()
    paths = export_policy(policy, ["csv", "json", "c"], tmp_path / "out")
    assert [p.name for p in paths] == [FILENAMES["csv"], FILENAMES["json"], FILENAMES["c"]]
    with open(paths[0], newline="") as fh:
        rows = list(csv.reader(fh))
    assert rows[0][:3] == ["state", "name", "-15 deg"] and rows[0][4] == "0 deg" and len(rows[0]) == 2 + policy.m
    assert [r[1] for r in rows[1:4]] == ["neighbours right / target right", "neighbours right / target aligned",
                                         "neighbours right / target left"]
    probs = np.array([[float(x) for x in r[2:]] for r in rows[1:]])
    assert np.array_equal(probs, policy.probabilities())
    back = Policy.load(paths[1])
    assert np.array_equal(back.H, policy.H) and back.theta_th_deg == policy.theta_th_deg


def test_json_export_is_the_policy_file(tmp_path):
    from pssim.policy import default_policy_path
    (path,) = export_policy(load_policy(), "json", tmp_path / "j")
    assert json.loads(path.read_text()) == json.loads(default_policy_path().read_text())


def test_bad_format_and_folders(tmp_path):
    with pytest.raises(ExportError, match="unknown export format 'rust'"):
        export_policy(load_policy(), "rust", tmp_path / "x")
    assert not (tmp_path / "x").exists()
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "pssim_policy.h").write_text("my own header")
    with pytest.raises(ExportError, match="pssim did not write"):
        export_policy(load_policy(), "c", mine, force=True)
    assert (mine / "pssim_policy.h").read_text() == "my own header"


def test_cli_export(tmp_path, capsys):
    out = tmp_path / "e"
    assert main(["export", "--format", "c,csv", "--out", str(out)]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines == [f"wrote {out / 'pssim_policy.h'}", f"wrote {out / 'policy.csv'}"]
    assert "source: shipped default (default_policy.json)" in (out / "pssim_policy.h").read_text()
    assert main(["export", "--format", "c", "--out", str(out)]) == 2          # not empty, no --force
    assert "use --force" in capsys.readouterr().err
    p = random_policy().save(tmp_path / "p.json")
    assert main(["export", str(p), "--format", "json", "--out", str(out), "--force", "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["formats"] == ["json"] and info["m"] == 5 and info["files"] == [str(out / "policy.json")]
    assert sorted(x.name for x in out.iterdir()) == [".pssim-output.json", "policy.csv", "policy.json",
                                                     "pssim_policy.h"]


@pytest.mark.parametrize("args, needle", [
    (["export", "MISSING", "--format", "c", "--out", "OUT"], "does not exist"),
    (["export", "--format", "c,rust", "--out", "OUT"], "unknown format 'rust'"),
])
def test_cli_bad_input_is_one_line(tmp_path, args, needle):
    args = [str(tmp_path / "missing.json") if a == "MISSING" else str(tmp_path / "o") if a == "OUT" else a
            for a in args]
    proc = subprocess.run([sys.executable, "-m", "pssim", *args], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    lines = [ln for ln in proc.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and needle in lines[0], proc.stderr
    assert not (tmp_path / "o").exists()
