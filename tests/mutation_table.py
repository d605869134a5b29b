"""The mutation table (issue 27): plant one single-line bug at a time in a clean copy of the
committed tree and run the fast tests that should see it. Not collected by pytest (no
``test_`` prefix); run it by hand, it takes tens of minutes on 2 cores:

    python tests/mutation_table.py --out docs/results/mutations.md [--only ID ...] [--jobs 1]

Each mutation names the exact text it replaces (it must occur exactly once in the files its
glob matches, else the row says "not applicable": the code moved) and the test files to run
(``-m "not slow"``, stopping at the first failure). A mutation is *caught* when those tests
fail, *missed* when they pass. The copy is ``git archive HEAD`` with the C kNN built in it, so
a dirty working tree does not leak in; numba recompiles whatever a mutated kernel file
touches (:mod:`pssim.fast.cache`), so a bug in a kernel reaches the kernels that inline it.

Rows 1-9 are the bugs issue 27 names (its other eleven were not listed); 10-20 are of the same
kind, in the model, the verdicts and the robots; 21-30 are new, in code written since.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


@dataclasses.dataclass(frozen=True)
class Mutation:
    id: int
    what: str
    where: str  # a glob relative to the tree's root
    old: str
    new: str
    tests: tuple


M = Mutation
MUTATIONS = (
    # -- the bugs issue 27 names ------------------------------------------------------------------
    M(1, "fast aligned percept: >= turned into >", "pssim/fast/step.py",
      "aln = np.int64((h0 * ux + h1 * uy >= cos_th * nn)", "aln = np.int64((h0 * ux + h1 * uy > cos_th * nn)",
      ("tests/test_planted_bugs.py",)),
    M(2, "elongation box along the mean heading, not the displacement", "pssim/fast/measure.py",
      "dx = cx - prev_cx if has_prev else hx / n", "dx = hx / n", ("tests/test_planted_bugs.py",)),
    M(3, "calibration drift in rad/min", "robots/calibration_figures.py",
      'math.degrees(st["dtheta"][i]) / straight_min', 'st["dtheta"][i] / straight_min',
      ("tests/test_planted_bugs.py",)),
    M(4, "calibration keeps the better robot's drift", "robots/calibration_figures.py",
      "out[k] = float(max((p[k] for p in per), key=abs))", "out[k] = float(min((p[k] for p in per), key=abs))",
      ("tests/test_planted_bugs.py",)),
    M(5, "export thresholds rounded, not floored", "pssim/export.py",
      "t = (Fraction(float(cum[s, a])) * scale) // total", "t = round(Fraction(float(cum[s, a])) * scale / total)",
      ("tests/test_planted_bugs.py", "tests/test_export.py")),
    M(6, "a 90% bootstrap interval", "evaluation/validate/verdicts.py",
      "seed: int = BOOTSTRAP_SEED, level: float = 0.95)", "seed: int = BOOTSTRAP_SEED, level: float = 0.90)",
      ("tests/test_planted_bugs.py", "tests/test_validate_verdicts.py")),
    M(7, "fast glow damped by eta, not 1 - eta", "pssim/episode.py",
      "f(1.0 - agent.eta), lazy", "f(agent.eta), lazy", ("tests/test_planted_bugs.py",)),
    M(8, "polarization without the square root (model)", "pssim/model/metrics.py",
      "return float(np.sqrt(mean @ mean))", "return float(mean @ mean)", ("tests/test_planted_bugs.py",)),
    M(9, "elongation box normal sign (fast)", "pssim/fast/measure.py",
      "b = -p[j, 0] * dy + p[j, 1] * dx", "b = p[j, 0] * dy + p[j, 1] * dx", ("tests/test_planted_bugs.py",)),
    # -- the same kind, in the model, the verdicts and the robots ----------------------------------
    M(10, "H damping towards 0 instead of 1", "pssim/model/learning.py",
      "return np.maximum(H - gamma * (H - 1.0) + upd, h_min)", "return np.maximum(H - gamma * H + upd, h_min)",
      ("tests/test_equations.py",)),
    M(11, "reward weights swapped", "pssim/model/learning.py",
      "return w_d * dterm + w_o * cos", "return w_o * dterm + w_d * cos", ("tests/test_equations.py",)),
    M(12, "action turns off by one step", "pssim/model/motion.py",
      "return (np.arange(m) - (m - 1) / 2) * dtheta_deg", "return (np.arange(m) - m / 2) * dtheta_deg",
      ("tests/test_equations.py",)),
    M(13, "action sampling: < instead of <= at the cumulative threshold", "pssim/model/motion.py",
      "a = np.sum(cum <= threshold[:, None], axis=1)", "a = np.sum(cum < threshold[:, None], axis=1)",
      ("tests/test_equations.py",)),
    M(14, "percept bins: left and right swapped", "pssim/model/percept.py",
      "return np.where(theta > theta_th_rad, LEFT, np.where(theta < -theta_th_rad, RIGHT, ALIGNED))",
      "return np.where(theta > theta_th_rad, RIGHT, np.where(theta < -theta_th_rad, LEFT, ALIGNED))",
      ("tests/test_equations.py",)),
    M(15, "arrival: < instead of <= the arrival radius", "pssim/model/episode.py",
      "(w[:, 0] * w[:, 0] + w[:, 1] * w[:, 1] <= ar2)", "(w[:, 0] * w[:, 0] + w[:, 1] * w[:, 1] < ar2)",
      ("tests/test_equations.py", "tests/test_planted_bugs.py")),
    M(16, "verdict PASS when the interval only touches the tolerance", "evaluation/validate/verdicts.py",
      "if low <= lo and hi <= high:", "if low <= hi and lo <= high:", ("tests/test_validate_verdicts.py",)),
    M(17, "contacts per robot-second instead of per robot-minute", "robots/monitors.py",
      "minutes = self.periods * self._dt / 60.0", "minutes = self.periods * self._dt",
      ("tests/test_robots_monitors.py",)),
    M(18, "wheel speeds: the turn's sign swapped", "robots/drive.py",
      "a = (v[i] - half) / r_left", "a = (v[i] + half) / r_left", ("tests/test_robots_drive.py",)),
    M(19, "the model's H floor ignored", "pssim/model/learning.py",
      "return np.maximum(H - gamma * (H - 1.0) + upd, h_min)", "return H - gamma * (H - 1.0) + upd",
      ("tests/test_equations.py",)),
    M(20, "a stale folder lock taken for a live one", "pssim/folderlock.py",
      "    except ProcessLookupError:\n        return False", "    except ProcessLookupError:\n        return True",
      ("tests/test_training_safety.py", "tests/test_planted_bugs.py")),
    # -- new: code written since -------------------------------------------------------------------
    M(21, "avoidance layer acts at the act distance too (<= ACT)", "pssim/safety.py",
      "near = (d < A) & used[None, :]", "near = (d <= A) & used[None, :]",
      ("tests/test_safety_layer.py", "tests/test_planted_bugs.py")),
    M(22, "avoidance layer turns towards what it sees", "pssim/safety.py",
      "away = np.where(push > 0, -g[\"OMAX_MRAD_S\"], np.where(push < 0, g[\"OMAX_MRAD_S\"],",
      "away = np.where(push > 0, g[\"OMAX_MRAD_S\"], np.where(push < 0, -g[\"OMAX_MRAD_S\"],",
      ("tests/test_safety_layer.py",)),
    M(23, "avoidance layer: no slow-down near the stop distance", "pssim/safety.py",
      "v1 = np.minimum(tdiv(v * k, 1000), VW)", "v1 = np.minimum(v, VW)", ("tests/test_safety_layer.py",)),
    M(24, "firmware shadow compares states, not actions", "robots/firmware.py",
      "bad_a = int(np.sum(fa != actions))", "bad_a = int(np.sum(fs != states))",
      ("tests/test_firmware_loop.py", "tests/test_validate_wiring.py")),
    M(25, "a controller's largest turn without abs", "evaluation/validate/job.py",
      "float(np.degrees(np.max(np.abs(turns))))", "float(np.degrees(np.max(turns)))",
      ("tests/test_validate_wiring.py", "tests/test_planted_bugs.py")),
    M(26, "validate keeps the layer on with [faults] set", "evaluation/validate/plan.py",
      "    if s.safety is None:\n        if perturbed:", "    if s.safety is None:\n        if False:",
      ("tests/test_validate_wiring.py",)),
    M(27, "the layer's acted share read from the twin for PyBullet", "evaluation/validate/judge.py",
      'out[f"acted_share_{w}"] = sum(vals) / len(vals) if vals else None',
      'out[f"acted_share_{w}"] = (sum(vals) / len(vals) if vals else None) if w == "kinematic" else 0.0',
      ("tests/test_validate_wiring.py", "tests/test_validate.py")),
    M(28, "stress allows k = n", "evaluation/stress/__init__.py",
      "    if k >= n:\n        what =", "    if k > n:\n        what =",
      ("tests/test_planted_bugs.py", "tests/test_stress.py", "tests/test_hostile_inputs.py")),
    M(29, "resume accepts an edited config without --accept-config", "pssim/training.py",
      "if keys and not accept_config:", "if False:", ("tests/test_training_safety.py",)),
    M(30, "a stress run file of other settings kept on resume", "evaluation/stress/runfiles.py",
      'if data.get("key") != key:', 'if data.get("key") != key and False:', ("tests/test_hostile_inputs.py",
                                                                                "tests/test_stress.py")),
)


def clean_copy(dest: Path) -> None:
    """``git archive HEAD`` into ``dest``, with the C kNN built in place."""
    dest.mkdir(parents=True)
    arc = subprocess.run(["git", "-C", str(ROOT), "archive", "HEAD"], check=True, capture_output=True).stdout
    subprocess.run(["tar", "-x", "-C", str(dest)], input=arc, check=True)
    subprocess.run([sys.executable, "setup.py", "-q", "build_ext", "--inplace"], cwd=dest, check=True,
                   capture_output=True)


def locate(tree: Path, mut: Mutation) -> tuple[Path, str] | str:
    """(the file, its text) where ``mut.old`` occurs exactly once, or why not."""
    hits = []
    for f in sorted(tree.glob(mut.where)):
        text = f.read_text(encoding="utf-8")
        if text.count(mut.old) == 1:
            hits.append((f, text))
        elif text.count(mut.old) > 1:
            return f"the text occurs {text.count(mut.old)} times in {f.relative_to(tree)}"
    if len(hits) != 1:
        return "not applicable: the text is not in " + mut.where if not hits else "in several files"
    return hits[0]


def run_tests(tree: Path, tests: tuple, env: dict, timeout: int) -> tuple[str, float, str]:
    present = [t for t in tests if (tree / t).is_file()]
    if not present:
        return "no tests", 0.0, "none of " + ", ".join(tests) + " exists"
    t0 = time.perf_counter()
    try:
        res = subprocess.run([sys.executable, "-m", "pytest", "-q", "-x", "-p", "no:cacheprovider", "-m", "not slow",
                              *present], cwd=tree, env=env, capture_output=True, text=True, timeout=timeout)
    except subprocess.TimeoutExpired:
        return "timeout", time.perf_counter() - t0, ""
    tail = (res.stdout.strip().splitlines() or [""])[-1]
    return ("passed" if res.returncode == 0 else "failed"), time.perf_counter() - t0, tail


def merged_rows(table: Path, fresh: list) -> list:
    """The rows of an earlier table (as (mutation, verdict, seconds, note)) with ``fresh``'s
    mutations replaced: a rerun of some rows (``--only``) keeps the others' results."""
    by_id = {m.id: m for m in MUTATIONS}
    done = {r[0].id for r in fresh}
    out = list(fresh)
    for line in table.read_text(encoding="utf-8").splitlines():
        cells = [c.strip() for c in line.strip("|").split("|")]
        if len(cells) == 6 and cells[0].isdigit() and int(cells[0]) not in done and int(cells[0]) in by_id:
            verdict, _, note = cells[4].partition(": ")
            out.append((by_id[int(cells[0])], verdict, float(cells[5]), note))
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", default="docs/results/mutations.md")
    ap.add_argument("--only", type=int, nargs="*")
    ap.add_argument("--timeout", type=int, default=900)
    args = ap.parse_args(argv)
    work = Path(tempfile.mkdtemp(prefix="pssim-mutants-"))
    tree = work / "tree"
    clean_copy(tree)
    env = {**os.environ, "PYTHONPATH": str(tree), "NUMBA_CACHE_DIR": str(work / "numba"), "MPLBACKEND": "Agg"}
    head = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", "HEAD"], capture_output=True,
                          text=True).stdout.strip()
    rows = []
    todo = [m for m in MUTATIONS if not args.only or m.id in args.only]
    for mut in todo:
        found = locate(tree, mut)
        if isinstance(found, str):
            rows.append((mut, "n/a", 0.0, found))
            print(f"{mut.id:2d} n/a     {found}", flush=True)
            continue
        f, text = found
        stat = f.stat()
        f.write_text(text.replace(mut.old, mut.new), encoding="utf-8")
        try:
            outcome, secs, tail = run_tests(tree, mut.tests, env, args.timeout)
        finally:
            f.write_text(text, encoding="utf-8")
            os.utime(f, ns=(stat.st_atime_ns, stat.st_mtime_ns))
        verdict = {"failed": "caught", "passed": "MISSED"}.get(outcome, outcome)
        rows.append((mut, verdict, secs, tail))
        print(f"{mut.id:2d} {verdict:7s} {secs:6.0f} s  {mut.what}  [{tail}]", flush=True)
    if args.only and (ROOT / args.out).is_file():
        rows = merged_rows(ROOT / args.out, rows)
    caught = sum(r[1] == "caught" for r in rows)
    decided = sum(r[1] in ("caught", "MISSED") for r in rows)
    lines = ["# Mutation table (issue 27)", "",
             f"`python tests/mutation_table.py` on commit {head}" + (f" (rows {', '.join(map(str, args.only))} "
                                                                    "rerun there, the others earlier)"
                                                                    if args.only else "") + ": one single-line bug at a time in a clean copy of "
             "the tree, the named fast tests run (`-m 'not slow'`, `-x`). "
             f"**{caught} of {decided} caught**" + (f" ({len(rows) - decided} not applicable)" if decided < len(rows)
                                                     else "") + ".", "",
             "| # | planted bug | file | tests | result | s |", "|---|---|---|---|---|---|"]
    for mut, verdict, secs, tail in sorted(rows, key=lambda r: r[0].id):
        lines.append(f"| {mut.id} | {mut.what} | `{mut.where}` | {', '.join(Path(t).name for t in mut.tests)} | "
                     f"{verdict}{'' if verdict in ('caught', 'MISSED') else ': ' + tail} | {secs:.0f} |")
    out = ROOT / args.out
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text("\n".join(lines) + "\n", encoding="utf-8")
    print(f"{caught} of {decided} caught -> {out}")
    shutil.rmtree(work, ignore_errors=True)
    return 0 if caught == decided else 1


if __name__ == "__main__":
    raise SystemExit(main())
