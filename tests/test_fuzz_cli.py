"""Property-based fuzzing of the command line with hostile files (issue 25).

Generated policy JSON (valid-looking and broken: wrong types, NaN / inf / huge numbers, deep
nesting, truncated text, booleans as numbers) and generated URDF text (the e-puck with mutated
attributes, missing links, loops, NaN / huge values) go through the real entry point in-process,
``pssim.cli.main([...])``, for ``pssim inspect FILE``, ``pssim export FILE --format json --out
DIR`` and ``pssim robots inspect FILE.urdf``. The property, for every input:

- exit 0, or exit 2 with exactly one line on stderr (``pssim: error: ...``);
- no traceback (no exception escapes ``main``), no ``RuntimeWarning``;
- on exit 0, ``--json`` output is strict JSON (no NaN / Infinity) and the probability table
  (``inspect``) is finite with rows summing to 1;
- nothing is written outside the given ``--out`` (the input folder, the working folder and
  the temporary folder hold afterwards what they held before);
- done in bounded time (the Hypothesis deadline).

Two profiles: the default one (CI-sized, well under a minute for the file) and the ``slow``
one (``python -m pytest -m slow tests/test_fuzz_cli.py``: ``PSSIM_FUZZ_EXAMPLES`` cases per
command, default 700). ``PSSIM_FUZZ_TALLY=FILE`` records every case's command and failure
kind (one JSON line each) instead of failing on the first, to count failures per kind.
"""

from __future__ import annotations

import contextlib
import copy
import io
import json
import math
import os
import tempfile
import time
import warnings
from datetime import timedelta
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from pssim.cli import main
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
        import shutil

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
