"""Property-based fuzzing of the command line with hostile files (issue 25).

Generated policy JSON (valid-looking and broken: wrong types, NaN / inf / huge numbers, deep
nesting, truncated text, booleans as numbers) and generated URDF text (the e-puck with mutated
attributes, missing links, loops, NaN / huge values) go through the real entry point in-process,
``pssim.cli.main([...])``, for ``pssim inspect FILE``, ``pssim export FILE --format json --out
DIR`` and ``pssim robots inspect FILE.urdf``; generated TOML preset files (a tiny valid config,
mutated) for ``pssim presets F``, ``pssim train --preset F`` and ``pssim evaluate --preset F``;
and a tiny real training folder with one file mutated (checkpoint.json mostly) for ``pssim train
--resume``. The property, for every input:

- exit 0, or exit 2 with exactly one line on stderr (``pssim: error: ...``);
- no traceback (no exception escapes ``main``), no ``RuntimeWarning``;
- on exit 0, ``--json`` output is strict JSON (no NaN / Infinity) and the probability table
  (``inspect``) is finite with rows summing to 1;
- nothing is written outside the given ``--out`` (the input folder, the working folder and
  the temporary folder hold afterwards what they held before);
- done in bounded time (the Hypothesis deadline).

Two profiles: the default one (CI-sized, well under a minute for the file) and the ``slow``
one (``python -m pytest -m slow tests/test_fuzz_cli.py``: ``PSSIM_FUZZ_EXAMPLES`` cases per
command, default 700). The CI profile runs 20 cases per policy or URDF command and
``PSSIM_FUZZ_CI_FILE_EXAMPLES`` (default 3) per preset or training-folder command.
``PSSIM_FUZZ_TALLY=FILE`` records every case's command and failure kind (one JSON line each)
instead of failing on the first, to count failures per kind; a case still running after
:data:`HANG_SECONDS` is stopped and counted as a hang.
"""

from __future__ import annotations

import contextlib
import copy
import functools
import io
import json
import math
import os
import shutil
import tempfile
import time
import warnings
from datetime import timedelta
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from pssim.cli import main
from pssim.config import Config
from pssim.policy import Policy, target_seeking_H

ROOT = Path(__file__).resolve().parents[1]
EPUCK = (ROOT / "urdf" / "epuck.urdf").read_text()
VALID_POLICY = Policy(target_seeking_H(), provenance={"command": "test"}).to_dict()
#: seconds one case may take (the property's "bounded time"; the deadline of the profiles)
CASE_SECONDS = 10.0
TALLY = os.environ.get("PSSIM_FUZZ_TALLY")
SLOW_EXAMPLES = int(os.environ.get("PSSIM_FUZZ_EXAMPLES", "700"))

# -- hostile values -----------------------------------------------------------------------------
_NUMBER_TEXT = ("NaN", "Infinity", "-Infinity", "1e999", "-1e999", "1e308", "-1e308", "5e-324", "0", "-0.0",
                "-1", "1e-300", "true", "false", "null", '"7"', "[]", "{}", "9" * 5000, "1.5", "3", "2")
hostile_json_value = st.sampled_from(_NUMBER_TEXT)


def _deep(depth: int, inner: str = "1") -> str:
    return "[" * depth + inner + "]" * depth


@st.composite
def policy_texts(draw) -> str:
    """Policy JSON text: the valid file, or one with 1 to 3 hostile mutations, or broken text."""
    kind = draw(st.sampled_from(("valid", "field", "h_entry", "h_row", "drop", "deep", "truncate", "garbage",
                                 "not_object", "multi")))
    data = copy.deepcopy(VALID_POLICY)
    # placeholders replaced by raw text after dumping (so NaN, 1e999 and huge ints survive verbatim)
    raw: dict[str, str] = {}

    def hole(text: str) -> str:
        key = f"@@{len(raw)}@@"
        raw[key] = text
        return key

    def mutate(which: str) -> None:
        if which == "field":
            key = draw(st.sampled_from(("k", "m", "dtheta_deg", "theta_th_deg", "version", "format", "provenance",
                                        "H")))
            data[key] = hole(draw(hostile_json_value))
        elif which in ("h_entry", "h_row"):
            if not isinstance(data.get("H"), list) or not data["H"]:
                data["H"] = copy.deepcopy(VALID_POLICY["H"])
            r = draw(st.integers(0, len(data["H"]) - 1))
            val = draw(hostile_json_value)
            if not isinstance(data["H"][r], list) or not data["H"][r]:
                data["H"][r] = [1.0]
            if which == "h_entry":
                data["H"][r][draw(st.integers(0, len(data["H"][r]) - 1))] = hole(val)
            else:
                data["H"][r] = [hole(val) for _ in data["H"][r]] if draw(st.booleans()) else hole(val)
        elif which == "drop" and data:
            data.pop(draw(st.sampled_from(sorted(data))), None)
        elif which == "deep":
            where = draw(st.sampled_from(("provenance", "H", "k", "top")))
            depth = draw(st.sampled_from((50, 200, 999, 5000, 100_000)))
            if where == "top":
                data.clear()
                data["x"] = hole(_deep(depth))
            elif where == "provenance":
                data["provenance"] = {"config": hole(_deep(depth, "{}"))}
            else:
                data[where] = hole(_deep(depth))
        elif which == "m_consistent":
            m = draw(st.sampled_from((1, 3, 9999, 2, 0)))
            data["m"] = m
            data["H"] = [[1.0] * max(m, 0) for _ in range(9)]

    if kind in ("field", "h_entry", "h_row", "drop", "deep"):
        mutate(kind)
    elif kind == "multi":
        for which in draw(st.lists(st.sampled_from(("field", "h_entry", "h_row", "drop", "deep", "m_consistent")),
                                   min_size=2, max_size=3)):
            mutate(which)
    text = json.dumps(data, indent=1)
    for key, val in raw.items():
        text = text.replace(f'"{key}"', val)
    if kind == "truncate":
        text = text[:draw(st.integers(0, len(text) - 1))]
    elif kind == "garbage":
        text = draw(st.sampled_from(("", " ", "\x00\x01", "\ufeff{}", "[1, 2", "{\"format\": \"pssim-policy\"",
                                     "\xff\xfe"))) + draw(st.text(max_size=40))
    elif kind == "not_object":
        text = draw(st.sampled_from(("[]", "1", "null", '"pssim-policy"', "NaN", "true")))
    return text


# -- URDF mutations -----------------------------------------------------------------------------
_URDF_VALUES = ("nan nan nan", "1e999 0 0", "1e308 1e308 1e308", "-1e308 0 0", "inf", "-inf", "nan", "1e999",
                "0", "-1", "1e-320", "abc", "", "1 2", "1 2 3 4", "0 0 0", "1e300", "-0.02", "true")
_ATTRS = (("origin", "xyz"), ("origin", "rpy"), ("axis", "xyz"), ("limit", "velocity"), ("limit", "effort"),
          ("cylinder", "radius"), ("cylinder", "length"), ("sphere", "radius"), ("mass", "value"),
          ("inertia", "ixx"), ("inertia", "iyy"), ("box", "size"))


@st.composite
def urdf_texts(draw) -> str:
    """URDF text: the e-puck with 1 to 3 mutations (attributes, links, joints), or broken text."""
    from lxml import etree

    root = etree.fromstring(EPUCK.encode())
    links = [el.get("name") for el in root.findall("link")]
    joints = root.findall("joint")
    n = draw(st.integers(0, 3))
    for _ in range(n):
        what = draw(st.sampled_from(("attr", "attr", "attr", "drop_link", "self_loop", "cycle", "dangling",
                                     "dup_child", "dup_link", "deep", "drop_joint_part")))
        if what == "attr":
            tag, attr = draw(st.sampled_from(_ATTRS))
            els = list(root.iter(tag))
            if els:
                els[draw(st.integers(0, len(els) - 1))].set(attr, draw(st.sampled_from(_URDF_VALUES)))
        elif what == "drop_link":
            name = draw(st.sampled_from(links))
            for el in root.findall("link"):
                if el.get("name") == name:
                    root.remove(el)
        elif joints:
            j = joints[draw(st.integers(0, len(joints) - 1))]
            parent, child = j.find("parent"), j.find("child")
            if what == "self_loop" and parent is not None and child is not None:
                child.set("link", parent.get("link"))
            elif what == "cycle" and parent is not None and child is not None:
                # a joint back from the child to the base: base -> wheel -> base
                back = etree.SubElement(root, "joint", name=f"back_{len(root)}", type="fixed")
                etree.SubElement(back, "parent", link=child.get("link"))
                etree.SubElement(back, "child", link=parent.get("link"))
            elif what == "dangling" and parent is not None:
                parent.set("link", draw(st.sampled_from(("nowhere", "", "left_wheel"))))
            elif what == "dup_child" and child is not None:
                dup = copy.deepcopy(j)
                dup.set("name", f"dup_{len(root)}")
                root.append(dup)
            elif what == "dup_link":
                root.append(copy.deepcopy(root.find("link")))
            elif what == "deep":
                el = root.find("link")
                for _ in range(draw(st.sampled_from((10, 100, 300)))):
                    el = etree.SubElement(el, "visual")
            elif what == "drop_joint_part":
                part = draw(st.sampled_from(("parent", "child", "axis", "limit", "origin")))
                el = j.find(part)
                if el is not None:
                    j.remove(el)
    text = etree.tostring(root, encoding="unicode")
    if draw(st.integers(0, 9)) == 0:
        text = text[:draw(st.integers(0, len(text) - 1))]
    return text


# -- running one case ---------------------------------------------------------------------------
def _strict_json(text: str):
    def bad(name):
        raise ValueError(f"non-finite number {name} in the JSON output")
    return json.loads(text, parse_constant=bad)


def _tree(d: Path) -> set[str]:
    return {str(p.relative_to(d)) for p in d.rglob("*")} if d.exists() else set()


def run_case(command: str, text: str, base: Path, *, as_json: bool) -> tuple[str | None, str]:
    """Run one case in ``base`` (an empty folder); (failure kind or None, details)."""
    inp = base / "in"
    work = base / "work"
    tmp = base / "tmp"
    for d in (inp, work, tmp):
        d.mkdir()
    name = "robot.urdf" if command == "robots inspect" else "policy.json"
    f = inp / name
    f.write_text(text, encoding="utf-8", errors="surrogatepass")
    out = base / "out"
    argv = {"inspect": ["inspect", str(f)], "export": ["export", str(f), "--format", "json", "--out", str(out)],
            "robots inspect": ["robots", "inspect", str(f)]}[command] + (["--json"] if as_json else [])
    stdout, stderr = io.StringIO(), io.StringIO()
    cwd, old_tmp = os.getcwd(), tempfile.tempdir
    kind, detail = None, ""
    t0 = time.perf_counter()
    try:
        os.chdir(work)
        tempfile.tempdir = str(tmp)
        with warnings.catch_warnings(record=True) as caught, contextlib.redirect_stdout(stdout), \
                contextlib.redirect_stderr(stderr):
            warnings.simplefilter("always")
            try:
                rc = main(argv)
            except SystemExit as exc:  # argparse
                rc = exc.code if isinstance(exc.code, int) else 2
    except RecursionError as exc:
        return "traceback RecursionError", repr(exc)[:200]
    except Exception as exc:  # noqa: BLE001 - what the property forbids
        return f"traceback {type(exc).__name__}", f"{exc}"[:200]
    finally:
        os.chdir(cwd)
        tempfile.tempdir = old_tmp
    seconds = time.perf_counter() - t0
    err_lines = [ln for ln in stderr.getvalue().splitlines() if ln.strip()]
    runtime = [w for w in caught if issubclass(w.category, RuntimeWarning)]
    if seconds > CASE_SECONDS:
        kind, detail = "too slow", f"{seconds:.1f} s"
    elif rc not in (0, 2):
        kind, detail = f"exit {rc}", stderr.getvalue()[:200]
    elif rc == 2 and (len(err_lines) != 1 or not err_lines[0].startswith("pssim: error: ")):
        kind, detail = "not one error line", stderr.getvalue()[:300]
    elif "Traceback" in stderr.getvalue():
        kind, detail = "traceback on stderr", stderr.getvalue()[:300]
    elif runtime:
        kind, detail = "RuntimeWarning", str(runtime[0].message)[:200]
    elif _tree(inp) != {name} or _tree(work) or _tree(tmp):
        kind, detail = "wrote outside --out", f"{_tree(inp) | _tree(work) | _tree(tmp)}"
    elif command == "export" and rc == 0 and not {"policy.json"} <= _tree(out):
        kind, detail = "export wrote nothing", f"{_tree(out)}"
    elif command == "export" and rc == 2 and _tree(out) - {".pssim-output.json"}:
        kind, detail = "export wrote on error", f"{_tree(out)}"
    elif rc == 0 and as_json:
        try:
            info = _strict_json(stdout.getvalue())
        except ValueError as exc:
            return "non-finite JSON output", str(exc)[:200]
        if command == "inspect":
            probs = info.get("probabilities") or []
            # the table is printed rounded to 6 decimals: each entry is within 5e-7 of its value
            if not probs or not all(all(math.isfinite(p) and p >= 0 for p in row)
                                    and abs(sum(row) - 1) <= 5e-7 * len(row) + 1e-9 for row in probs):
                kind, detail = "probabilities not a distribution", f"{probs[:2]}"
            elif not all(math.isfinite(info[k]) for k in ("average_entropy", "average_certainty")):
                kind, detail = "non-finite summary", ""
    if command == "export" and rc == 0 and kind is None:
        try:
            Policy.load(out / "policy.json")
        except Exception as exc:  # noqa: BLE001
            kind, detail = "export does not load back", str(exc)[:200]
    return kind, detail


def _check(command: str, text: str, as_json: bool) -> None:
    base = Path(tempfile.mkdtemp(prefix="pssim-fuzz-"))
    try:
        kind, detail = run_case(command, text, base, as_json=as_json)
    finally:
        shutil.rmtree(base, ignore_errors=True)
    if TALLY:
        with open(TALLY, "a") as fh:
            fh.write(json.dumps({"command": command, "kind": kind, "detail": detail,
                                 "input": text[:300]}) + "\n")
        return
    assert kind is None, f"pssim {command}: {kind}: {detail}\ninput: {text[:500]!r}"


@pytest.fixture(scope="module", autouse=True)
def _warm():
    """Import every command module once (the first ``robots inspect`` imports yourdfpy, trimesh)."""
    with contextlib.redirect_stdout(io.StringIO()):
        main(["robots", "inspect", str(ROOT / "urdf" / "epuck.urdf"), "--json"])


_CI = settings(max_examples=20, deadline=None if TALLY else timedelta(seconds=CASE_SECONDS), database=None,
               suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
_SLOW = settings(_CI, max_examples=SLOW_EXAMPLES)


# -- the CI profile -----------------------------------------------------------------------------
@_CI
@given(text=policy_texts(), as_json=st.booleans())
def test_inspect_any_policy_text(text, as_json):
    _check("inspect", text, as_json)


@_CI
@given(text=policy_texts(), as_json=st.booleans())
def test_export_any_policy_text(text, as_json):
    _check("export", text, as_json)


@_CI
@given(text=urdf_texts(), as_json=st.booleans())
def test_robots_inspect_any_urdf_text(text, as_json):
    _check("robots inspect", text, as_json)


# -- the slow profile ---------------------------------------------------------------------------
@pytest.mark.slow
@_SLOW
@given(text=policy_texts(), as_json=st.booleans())
def test_slow_inspect_any_policy_text(text, as_json):
    _check("inspect", text, as_json)


@pytest.mark.slow
@_SLOW
@given(text=policy_texts(), as_json=st.booleans())
def test_slow_export_any_policy_text(text, as_json):
    _check("export", text, as_json)


@pytest.mark.slow
@_SLOW
@given(text=urdf_texts(), as_json=st.booleans())
def test_slow_robots_inspect_any_urdf_text(text, as_json):
    _check("robots inspect", text, as_json)


# == TOML presets and configs, and training folders (checkpoints) ==============================
# Generated TOML (the tiny valid config below, mutated: wrong types, booleans for numbers, NaN /
# inf / huge / negative values, unknown and missing sections and keys, deep nesting, non-UTF-8
# bytes, huge strings, broken text) goes to every command that reads a preset file at a cheap
# size: ``pssim presets F``, ``pssim train --preset F`` and ``pssim evaluate --preset F``. And a
# tiny real training folder, copied per case with one of its files mutated (checkpoint.json
# mostly; log.csv, probabilities.csv, manifest.json, config.toml, a snapshot), is resumed with
# ``pssim train --resume --out COPY``. Besides the property above: on exit 2 the folder holds
# byte for byte what it held before (the original results are not lost), and on exit 0 its log
# holds episodes 1..E in order and its checkpoint E.

#: the valid config every TOML case starts from: a training of 2 episodes of 15 steps of 4 agents
TINY = {"agent": {"k": 2, "m": 5, "dtheta_deg": 5.0, "theta_th_deg": 10.0, "eta": 0.5, "gamma": 1e-4,
                  "w_d": 0.5, "w_o": 0.5, "reward_aggregation": "sum", "gamma_per": "step"},
        "scenario": {"N": 4, "R0": 30.0, "target": [60.0, 60.0], "target_velocity": [0.0, 0.0], "v": 1.0,
                     "dt": 1.0, "steps": 15, "arrival_radius": 20.0, "min_separation": 0.0},
        "training": {"episodes": 2, "runs": 1, "seed": 0, "snapshots": [1], "checkpoint_every": 1}}
#: optional sections, at their defaults (so the valid case stays valid for the training kernel)
OPTIONAL = {"perception": {"model": "global", "range_m": 0.0, "bearing_noise_deg": 0.0, "packet_loss": 0.0,
                           "latency_steps": 0, "target_bearing_noise_deg": 0.0},
            "actuation": {"wheel_gain_noise_pct": 0.0, "motor_force_frac": 1.0, "final_speed_frac": 1.0},
            "faults": {"stop_share": 0.0, "stop_robots": [], "push_direction_deg": 90.0},
            "arena": {"wall": "none", "wall_center_m": [0.0, 0.0], "box_centers_m": [], "dense_start": False},
            "safety": {"enabled": False, "count": 8, "noise_m": 0.002},
            "robot": {"name": "tiny", "wheel_radius_m": 0.02}, "physics": {"hz": 240}}
_TOML_VALUES = ("nan", "-nan", "inf", "-inf", "1e999", "1e308", "-1e308", "5e-324", "0", "-0.0", "-1", "-7.5",
                "true", "false", '"7"', '""', "[]", "{}", "[1, 2]", '[1, "a"]', "[true]", "[nan, 1]", "[[1, 2]]",
                "{a = 1}", "1979-05-27T07:32:00Z", "07:32:00", "9223372036854775807", "-9223372036854775808",
                "9" * 400, "9" * 5000, "0x7fffffff", "1.5", "3", "2", "1", "1e12", '"' + "x" * 100_000 + '"')


def _toml_literal(val) -> str:
    if isinstance(val, bool):
        return "true" if val else "false"
    if isinstance(val, str):
        return json.dumps(val)
    if isinstance(val, list):
        return "[" + ", ".join(_toml_literal(v) for v in val) + "]"
    return repr(val)


@st.composite
def toml_bytes(draw) -> bytes:
    """Preset file bytes: the tiny valid config, or one with 1 to 3 hostile mutations, or broken bytes."""
    kind = draw(st.sampled_from(("valid", "value", "value", "value", "unknown", "drop", "section", "deep",
                                 "multi", "truncate", "bytes", "huge", "not_table")))
    secs: dict[str, dict[str, str]] = {s: {k: _toml_literal(v) for k, v in t.items()} for s, t in TINY.items()}
    for name in draw(st.lists(st.sampled_from(sorted(OPTIONAL)), max_size=2, unique=True)):
        secs[name] = {k: _toml_literal(v) for k, v in OPTIONAL[name].items()}
    top: list[str] = ['name = "fuzz"']

    def mutate(which: str) -> None:
        if which == "value":
            sec = draw(st.sampled_from(sorted(secs)))
            if secs[sec]:
                key = draw(st.sampled_from(sorted(secs[sec])))
                secs[sec][key] = draw(st.sampled_from(_TOML_VALUES))
        elif which == "unknown":
            where = draw(st.sampled_from(("key", "section", "top")))
            if where == "key":
                secs[draw(st.sampled_from(sorted(secs)))]["bogus_key"] = draw(st.sampled_from(_TOML_VALUES[:20]))
            elif where == "section":
                secs["bogus"] = {"x": "1"}
            else:
                top.append("bogus = 1")
        elif which == "drop":
            sec = draw(st.sampled_from(sorted(secs)))
            if draw(st.booleans()) or not secs[sec]:
                del secs[sec]
            else:
                del secs[sec][draw(st.sampled_from(sorted(secs[sec])))]
        elif which == "section":  # a section that is not a table, or an array of tables
            sec = draw(st.sampled_from(("agent", "scenario", "training", "robot", "physics", "perception")))
            secs.pop(sec, None)
            top.append(draw(st.sampled_from((f"{sec} = 3", f'{sec} = "x"', f"{sec} = [1, 2]",
                                             f"[[{sec}]]\nk = 2", f"{sec} = {{k = {{m = 1}}}}"))))
        elif which == "deep":
            depth = draw(st.sampled_from((30, 200, 999, 5000, 50_000)))
            sec = draw(st.sampled_from(sorted(secs)))
            key = draw(st.sampled_from(sorted(secs[sec]) or ["deep"]))
            secs[sec][key] = draw(st.sampled_from(("[" * depth + "1" + "]" * depth,
                                                    "{a = " * depth + "1" + "}" * depth)))

    if kind in ("value", "unknown", "drop", "section", "deep"):
        mutate(kind)
    elif kind == "multi":
        for which in draw(st.lists(st.sampled_from(("value", "unknown", "drop", "section", "deep")),
                                   min_size=2, max_size=3)):
            mutate(which)
    elif kind == "huge":
        top.append('description = "' + "d" * draw(st.sampled_from((10_000, 1_000_000, 20_000_000))) + '"')
    elif kind == "not_table":
        top.append(draw(st.sampled_from(("agent.k = 3", "scenario.N.x = 1", '"" = 1', "a.b.c.d.e.f = 1"))))
    lines = top + [""]
    for sec, vals in secs.items():
        lines.append(f"[{sec}]")
        lines += [f"{k} = {v}" for k, v in vals.items()] + [""]
    data = "\n".join(lines).encode("utf-8")
    if kind == "truncate":
        data = data[:draw(st.integers(0, len(data) - 1))]
    elif kind == "bytes":
        junk = draw(st.sampled_from((b"\xff\xfe", b"\x00", b"\xc3\x28", b"\xef\xbb\xbf", b"\x80" * 10,
                                     b"\xed\xa0\x80", b"\r", b"[agent\n")))
        at = draw(st.integers(0, len(data)))
        data = data[:at] + junk + data[at:]
    return data


def _files(d: Path) -> dict[str, bytes]:
    """Every file under ``d`` (path -> bytes), the folder lock's record aside."""
    return {str(p.relative_to(d)): p.read_bytes() for p in sorted(d.rglob("*"))
            if p.is_file() and p.name != ".pssim-lock"} if d.exists() else {}


@contextlib.contextmanager
def _figures_unrendered():
    """Figures are built from their data but saved as empty files: rendering a training's two
    PNGs takes seconds a case (the figures' inputs are still read and plotted)."""
    try:
        from matplotlib.figure import Figure
    except ImportError:  # pragma: no cover - no matplotlib: no figures are drawn anyway
        yield
        return
    from unittest import mock

    def save(self, fname, *args, **kwargs):
        Path(fname).write_bytes(b"")
    with mock.patch.object(Figure, "savefig", save):
        yield


def _call(argv: list[str], base: Path) -> tuple[str | None, str, int, str]:
    """Run ``pssim argv`` in-process from ``base/work`` with the temporary folder ``base/tmp``:
    (failure kind or None, details, exit status, stdout). The shared part of the property:
    exit 0 or 2 with one error line, no traceback, no RuntimeWarning, in bounded time, nothing
    in the working or temporary folder."""
    work, tmp = base / "work", base / "tmp"
    for d in (work, tmp):
        d.mkdir(exist_ok=True)
    stdout, stderr = io.StringIO(), io.StringIO()
    cwd, old_tmp = os.getcwd(), tempfile.tempdir
    t0 = time.perf_counter()
    rc = None
    try:
        os.chdir(work)
        tempfile.tempdir = str(tmp)
        with warnings.catch_warnings(record=True) as caught, contextlib.redirect_stdout(stdout), \
                contextlib.redirect_stderr(stderr), _figures_unrendered():
            warnings.simplefilter("always")
            try:
                rc = main(argv)
            except SystemExit as exc:  # argparse
                rc = exc.code if isinstance(exc.code, int) else 2
    except RecursionError as exc:
        return "traceback RecursionError", repr(exc)[:200], 1, ""
    except MemoryError as exc:
        return "traceback MemoryError", repr(exc)[:200], 1, ""
    except Exception as exc:  # noqa: BLE001 - what the property forbids
        return f"traceback {type(exc).__name__}", f"{exc}"[:200], 1, ""
    finally:
        os.chdir(cwd)
        tempfile.tempdir = old_tmp
    seconds = time.perf_counter() - t0
    err = stderr.getvalue()
    err_lines = [ln for ln in err.splitlines() if ln.strip()]
    runtime = [w for w in caught if issubclass(w.category, RuntimeWarning)]
    if seconds > CASE_SECONDS:
        return "too slow", f"{seconds:.1f} s", rc, ""
    if rc not in (0, 2):
        return f"exit {rc}", err[:200], rc, ""
    if rc == 2 and (len(err_lines) != 1 or not err_lines[0].startswith("pssim: error: ")):
        return "not one error line", err[:300], rc, ""
    if "Traceback" in err:
        return "traceback on stderr", err[:300], rc, ""
    if runtime:
        return "RuntimeWarning", str(runtime[0].message)[:200], rc, ""
    if _tree(work) or _tree(tmp):
        return "wrote outside --out", f"{_tree(work) | _tree(tmp)}", rc, ""
    return None, err_lines[0][:200] if err_lines else "", rc, stdout.getvalue()


@functools.lru_cache(maxsize=1)
def _scratch() -> Path:
    """A folder for the files every case shares (removed when the tests end)."""
    import atexit

    d = Path(tempfile.mkdtemp(prefix="pssim-fuzz-shared-"))
    atexit.register(shutil.rmtree, d, ignore_errors=True)
    return d


@functools.lru_cache(maxsize=1)
def _tiny_policy() -> Path:
    """A policy of the tiny config's agent (k = 2, m = 5), for ``evaluate``."""
    d = _scratch()
    cfg = Config.from_dict(copy.deepcopy(TINY))
    Policy.from_agent_config(cfg.agent, np.ones((9, cfg.agent.m)), {"command": "test"}).save(d / "policy.json")
    return d / "policy.json"


@functools.lru_cache(maxsize=None)
def _warmed(command: str) -> None:
    """One valid case of ``command`` run untimed (numba kernels loaded, modules imported)."""
    base = Path(tempfile.mkdtemp(prefix="pssim-fuzz-warm-"))
    data = "\n".join(f"[{s}]\n" + "\n".join(f"{k} = {_toml_literal(v)}" for k, v in t.items())
                     for s, t in TINY.items()).encode()
    run_toml_case("presets", data, base)  # not timed: imports
    shutil.rmtree(base)
    base.mkdir()
    run_toml_case(command, data, base, as_json=False, warm=False)
    shutil.rmtree(base, ignore_errors=True)


#: the size of every train and evaluate case, whatever the file says (a file that drops the keys
#: gets the paper's 30 runs x 5000 episodes x 10,000 steps: valid, and hours). The file's own
#: values are still read and validated first; only valid ones are overridden.
_SMALL = ["--n", "4", "--steps", "15"]
_SMALL_TRAINING = ["--episodes", "2", "--runs", "1"]


def run_toml_case(command: str, data: bytes, base: Path, *, as_json: bool = False,
                  warm: bool = True) -> tuple[str | None, str]:
    """One TOML case: ``command`` on the preset file ``data``; (failure kind or None, details)."""
    if warm and command in ("train", "evaluate"):
        _warmed(command)
    inp = base / "in"
    inp.mkdir()
    f = inp / "preset.toml"
    f.write_bytes(data)
    out = base / "out"
    argv = {"presets": ["presets", str(f)],
            "train": ["train", "--preset", str(f), "--out", str(out), "--no-progress"] + _SMALL + _SMALL_TRAINING,
            "evaluate": ["evaluate", "--preset", str(f), "--policy", str(_tiny_policy()), "--seeds", "1",
                         "--out", str(out), "--no-progress"] + _SMALL}[command] + (["--json"] if as_json else [])
    kind, detail, rc, stdout = _call(argv, base)
    if kind is not None:
        return kind, detail
    if _files(inp) != {"preset.toml": data}:
        return "wrote outside --out", f"{_tree(inp)}"
    if rc == 2 and _tree(out) - {".pssim-output.json", ".pssim-lock"}:
        return f"{command} wrote on error", f"{sorted(_tree(out))[:6]}"
    if rc == 0 and as_json:
        try:
            _strict_json(stdout)
        except ValueError as exc:
            return "non-finite JSON output", str(exc)[:200]
    return None, detail


@functools.lru_cache(maxsize=1)
def _tiny_training() -> Path:
    """A real training folder of the tiny config: 3 episodes, checkpointed each, snapshots 1 and 2."""
    d = _scratch()
    cfg = copy.deepcopy(TINY)
    cfg["training"].update(episodes=3, snapshots=[1, 2])
    (d / "tiny.toml").write_text("\n".join(f"[{s}]\n" + "\n".join(f"{k} = {_toml_literal(v)}" for k, v in t.items())
                                           for s, t in cfg.items()) + "\n")
    with contextlib.redirect_stdout(io.StringIO()), _figures_unrendered():
        assert main(["train", "--preset", str(d / "tiny.toml"), "--out", str(d / "train"), "--no-progress"]) == 0
    return d / "train"


_CHECKPOINT_NUMBERS = ("-5", "-1", "0", "1", "2", "3", "4", "1e400", "-1e400", "NaN", "Infinity", "-Infinity",
                       "3.0", "2.5", "true", "false", "null", '"3"', "[]", "{}", "9" * 5000, "1e308", "5e-324",
                       "9223372036854775808")


@st.composite
def folder_mutations(draw) -> tuple[str, bytes | None]:
    """(file in the training folder, its new bytes or None to delete it), mostly checkpoint.json."""
    target = draw(st.sampled_from(("checkpoint",) * 6 + ("log", "probabilities", "manifest", "config", "snapshot",
                                                          "policy", "marker")))
    path = {"checkpoint": "run_000/checkpoint.json", "log": "run_000/log.csv",
            "probabilities": "run_000/probabilities.csv", "manifest": "manifest.json", "config": "config.toml",
            "snapshot": "run_000/snapshots/policy_ep000001.json", "policy": "run_000/policy.json",
            "marker": ".pssim-output.json"}[target]
    original = (_tiny_training() / path).read_bytes()
    how = draw(st.sampled_from(("fields", "fields", "fields", "delete", "truncate", "bytes", "deep", "rows")
                               if target == "checkpoint" else ("delete", "truncate", "bytes", "rows", "rows", "json")))
    if how == "delete":
        return path, None
    if how == "truncate":
        return path, original[:draw(st.integers(0, max(len(original) - 1, 0)))]
    if how == "bytes":
        junk = draw(st.sampled_from((b"\xff\xfe", b"\x00", b"\x80" * 10, b"\n\n", b"NaN", b",", b"\r\n")))
        at = draw(st.integers(0, len(original)))
        return path, original[:at] + junk + original[at:]
    if how == "deep":
        depth = draw(st.sampled_from((200, 999, 5000, 100_000)))
        inner = "[" * depth + "1" + "]" * depth
        return path, draw(st.sampled_from((f'{{"episodes_done": 3, "H": {inner}}}', f'{{"episodes_done": {inner}}}',
                                           inner))).encode()
    if how == "rows":  # csv rows dropped, duplicated, reordered, or a hostile cell; JSON/TOML lines likewise
        lines = original.decode("utf-8").splitlines(keepends=True)
        op = draw(st.sampled_from(("drop", "dup", "swap", "cell", "extra")))
        i = draw(st.integers(0, max(len(lines) - 1, 0)))
        if op == "drop" and lines:
            del lines[i]
        elif op == "dup" and lines:
            lines.insert(i, lines[i])
        elif op == "swap" and len(lines) > 2:
            j = draw(st.integers(1, len(lines) - 1))
            lines[i], lines[j] = lines[j], lines[i]
        elif op == "cell" and lines:
            cells = lines[i].rstrip("\n").split(",")
            cells[draw(st.integers(0, len(cells) - 1))] = draw(st.sampled_from(_CHECKPOINT_NUMBERS))
            lines[i] = ",".join(cells) + "\n"
        else:
            lines.append(draw(st.sampled_from(("4,0.1,1,0.5,0.2,10,0.01\n", "x\n", "\n", "[extra]\nk = 1\n"))))
        return path, "".join(lines).encode("utf-8")
    if how == "json":  # a top-level field of a JSON file, or a key of config.toml, replaced
        if path.endswith(".json"):
            try:
                data = json.loads(original)
            except ValueError:
                return path, original
            if isinstance(data, dict) and data:
                key = draw(st.sampled_from(sorted(data)))
                data[key] = "@@hole@@"
                return path, json.dumps(data).replace('"@@hole@@"', draw(st.sampled_from(_CHECKPOINT_NUMBERS))).encode()
            return path, original
        lines = original.decode().splitlines(keepends=True)
        i = draw(st.integers(0, len(lines) - 1))
        if " = " in lines[i]:
            lines[i] = lines[i].split(" = ")[0] + " = " + draw(st.sampled_from(_TOML_VALUES[:-1])) + "\n"
        return path, "".join(lines).encode()
    # checkpoint fields: episodes_done and H entries, rows, shape; extra and missing keys; not an object
    data = json.loads(original)
    raw: dict[str, str] = {}

    def hole(text: str) -> str:
        raw[f"@@{len(raw)}@@"] = text
        return f"@@{len(raw) - 1}@@"
    for which in draw(st.lists(st.sampled_from(("done", "done", "entry", "row", "shape", "drop", "extra", "object")),
                               min_size=1, max_size=2)):
        if which == "done":
            data["episodes_done"] = hole(draw(st.sampled_from(_CHECKPOINT_NUMBERS)))
        elif which == "entry" and isinstance(data.get("H"), list) and data["H"] and isinstance(data["H"][0], list):
            r = draw(st.integers(0, len(data["H"]) - 1))
            if isinstance(data["H"][r], list) and data["H"][r]:
                data["H"][r][draw(st.integers(0, len(data["H"][r]) - 1))] = hole(draw(st.sampled_from(
                    _CHECKPOINT_NUMBERS)))
        elif which == "row" and isinstance(data.get("H"), list) and data["H"]:
            data["H"][draw(st.integers(0, len(data["H"]) - 1))] = hole(draw(st.sampled_from(_CHECKPOINT_NUMBERS)))
        elif which == "shape":
            data["H"] = draw(st.sampled_from(([[1.0] * 5] * 8, [[1.0] * 4] * 9, [[1.0] * 5] * 10, [], [[]] * 9,
                                              [[1.0] * 5] * 9 + [[1.0]], [[[1.0]] * 5] * 9)))
        elif which == "drop":
            data.pop(draw(st.sampled_from(("episodes_done", "H"))), None)
        elif which == "extra":
            data["extra"] = hole(draw(st.sampled_from(_CHECKPOINT_NUMBERS)))
        elif which == "object":
            return path, draw(st.sampled_from((b"[]", b"1", b"null", b'"x"', b"NaN", b"{}", b""))) or b" "
    text = json.dumps(data)
    for key, val in raw.items():
        text = text.replace(f'"{key}"', val)
    return path, text.encode()


def run_resume_case(mutation: tuple[str, bytes | None], base: Path, *, grow: bool,
                    as_json: bool) -> tuple[str | None, str]:
    """One training-folder case: the tiny training copied, one file mutated, resumed."""
    rel, data = mutation
    folder = base / "train"
    shutil.copytree(_tiny_training(), folder)
    if data is None:
        (folder / rel).unlink()
    else:
        (folder / rel).write_bytes(data)
    _warmed("train")
    before = _files(folder)
    argv = ["train", "--resume", "--out", str(folder), "--no-progress"] + (["--episodes", "5"] if grow else []) + \
        (["--json"] if as_json else [])
    kind, detail, rc, stdout = _call(argv, base)
    if kind is not None:
        return kind, detail
    after = _files(folder)
    if rc == 2 and after != before:
        changed = sorted(k for k in set(before) | set(after) if before.get(k) != after.get(k))
        return "folder changed on error", f"{changed[:6]}"
    if rc == 0:
        episodes = 5 if grow else 3
        try:
            rows = [ln.split(",")[0] for ln in (folder / "run_000" / "log.csv").read_text().splitlines()[1:]]
            done = json.loads((folder / "run_000" / "checkpoint.json").read_text())["episodes_done"]
            Policy.load(folder / "run_000" / "policy.json")
        except Exception as exc:  # noqa: BLE001
            return "resumed folder unreadable", f"{type(exc).__name__}: {exc}"[:200]
        if rows != [str(e) for e in range(1, episodes + 1)] or done != episodes:
            return "resumed folder inconsistent", f"log episodes {rows}, checkpoint {done}"
        if as_json:
            try:
                _strict_json(stdout)
            except ValueError as exc:
                return "non-finite JSON output", str(exc)[:200]
    return None, detail


class _Hang(BaseException):
    """A case ran past :data:`HANG_SECONDS` (raised by the alarm)."""


#: seconds after which a case is stopped as a hang (the deadline alone would wait for it)
HANG_SECONDS = 60


def _bounded(run, base: Path) -> tuple[str | None, str]:
    """``run(base)``, stopped as ``hang`` after :data:`HANG_SECONDS` (an alarm in the main thread)."""
    import signal

    def alarm(signum, frame):
        raise _Hang()
    old = signal.signal(signal.SIGALRM, alarm)
    signal.alarm(HANG_SECONDS)
    try:
        return run(base)
    except _Hang:
        return "hang", f"over {HANG_SECONDS} s"
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)


def _check_case(command: str, shown: str, run) -> None:
    base = Path(tempfile.mkdtemp(prefix="pssim-fuzz-"))
    if TALLY:  # the case about to run, so a hang can be named
        Path(TALLY + ".current").write_text(json.dumps({"command": command, "input": shown}) + "\n")
    try:
        kind, detail = _bounded(run, base)
    finally:
        shutil.rmtree(base, ignore_errors=True)
    if TALLY:
        with open(TALLY, "a") as fh:
            fh.write(json.dumps({"command": command, "kind": kind, "detail": detail, "input": shown[:300]}) + "\n")
        return
    assert kind is None, f"pssim {command}: {kind}: {detail}\ninput: {shown[:500]}"


def _toml_shown(data: bytes) -> str:
    """The lines of ``data`` that the valid tiny config does not have (each cut at 100 bytes)."""
    plain = {f"{k} = {_toml_literal(v)}".encode() for t in list(TINY.values()) + list(OPTIONAL.values())
             for k, v in t.items()} | {f"[{s}]".encode() for s in list(TINY) + list(OPTIONAL)} | {b"", b'name = "fuzz"'}
    odd = [ln[:100] for ln in data.split(b"\n") if ln not in plain]
    return f"{len(data)} bytes; lines not in the valid config: {odd[:6]!r}"


def _check_toml(command: str, data: bytes, as_json: bool) -> None:
    _check_case(command, _toml_shown(data), lambda base: run_toml_case(command, data, base, as_json=as_json))


def _check_resume(mutation, grow: bool, as_json: bool) -> None:
    rel, data = mutation
    _check_case("train --resume", f"{rel}: " + ("deleted" if data is None else f"{data[:300]!r}"),
                lambda base: run_resume_case(mutation, base, grow=grow, as_json=as_json))


_CI_FILES = settings(_CI, max_examples=int(os.environ.get("PSSIM_FUZZ_CI_FILE_EXAMPLES", "3")))


@_CI_FILES
@given(data=toml_bytes(), as_json=st.booleans())
def test_presets_any_toml(data, as_json):
    _check_toml("presets", data, as_json)


@_CI_FILES
@given(data=toml_bytes(), as_json=st.booleans())
def test_train_any_toml(data, as_json):
    _check_toml("train", data, as_json)


@_CI_FILES
@given(data=toml_bytes(), as_json=st.booleans())
def test_evaluate_any_toml(data, as_json):
    _check_toml("evaluate", data, as_json)


@_CI_FILES
@given(mutation=folder_mutations(), grow=st.booleans(), as_json=st.booleans())
def test_resume_any_training_folder(mutation, grow, as_json):
    _check_resume(mutation, grow, as_json)


@pytest.mark.slow
@_SLOW
@given(data=toml_bytes(), as_json=st.booleans())
def test_slow_presets_any_toml(data, as_json):
    _check_toml("presets", data, as_json)


@pytest.mark.slow
@_SLOW
@given(data=toml_bytes(), as_json=st.booleans())
def test_slow_train_any_toml(data, as_json):
    _check_toml("train", data, as_json)


@pytest.mark.slow
@_SLOW
@given(data=toml_bytes(), as_json=st.booleans())
def test_slow_evaluate_any_toml(data, as_json):
    _check_toml("evaluate", data, as_json)


@pytest.mark.slow
@_SLOW
@given(mutation=folder_mutations(), grow=st.booleans(), as_json=st.booleans())
def test_slow_resume_any_training_folder(mutation, grow, as_json):
    _check_resume(mutation, grow, as_json)
