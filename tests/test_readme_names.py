"""The README names only what exists (issue 27): every ``--option`` of its command table belongs to
the command of its row (the real argparse parsers, :func:`pssim.cli.build_parser`), every other
``--option`` it names belongs to some command, and every repository file it names exists.

Files checked: each backticked path under a top-level folder of the repository
(``pssim/data/default_policy.json``, ``urdf/*.urdf``, ``examples/x.py:Class``), and each file
or folder of the "Layout" section, resolved in the folder of its bullet (```robots/`: ... `drive.py```
is ``robots/drive.py`` or a file of that name below ``robots/``). Names of files that commands
write (``timeseries.csv``, ``config.toml``) are not repository files and are not checked.
"""

from __future__ import annotations

import argparse
import re
from pathlib import Path

import pytest

from pssim.cli import build_parser

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
TOP = ("pssim", "robots", "evaluation", "docs", "tests", "benchmarks", "urdf", "examples")

#: README names that are stale today but sit on lines someone else owns right now: each entry
#: is (name as resolved, why). Fix the README line, then remove the entry.
KNOWN_STALE: dict[str, str] = {}

_OPTION = re.compile(r"(?<![\w-])--[a-z][a-z0-9-]*")
_CODE = re.compile(r"`([^`]+)`")


def _subparsers(parser: argparse.ArgumentParser) -> dict[str, argparse.ArgumentParser]:
    out: dict[str, argparse.ArgumentParser] = {}
    for action in parser._actions:  # argparse keeps no public list of a parser's subcommands
        if isinstance(action, argparse._SubParsersAction):
            out.update(action.choices)
    return out


def _options(parser: argparse.ArgumentParser, deep: bool) -> set[str]:
    opts = {s for a in parser._actions for s in a.option_strings}
    if deep:
        for sub in _subparsers(parser).values():
            opts |= _options(sub, True)
    return opts


def command_parsers(command: str, root: argparse.ArgumentParser) -> list[argparse.ArgumentParser]:
    """The parsers a README command names: ``pssim robots inspect FILE`` -> robots inspect;
    alternatives ``a|b`` -> each; a command whose next word is a placeholder (``experiment NAME``)
    -> it and every subcommand below it."""
    words = command.replace("\\|", "|").split()[1:]
    level = [root]
    for w in words:
        subs = {name: p for parser in level for name, p in _subparsers(parser).items()}
        names = [x for x in w.split("|") if x in subs]
        if not names:
            break
        level = [subs[x] for x in names]
    return level


def command_rows(text: str) -> list[tuple[str, list[str], str]]:
    """(row text, commands in its first cell, the whole row) of the README's command table."""
    rows, inside = [], False
    for line in text.splitlines():
        if line.startswith("| command |"):
            inside = True
            continue
        if inside and not line.startswith("|"):
            break
        if inside and not line.startswith("|---"):
            first = line.split(" | ")[0]
            commands = [c for c in _CODE.findall(first) if c.startswith("pssim ")]
            if commands:  # rows of scripts (`python examples/tutorial.py ...`) have their own options
                rows.append((first, commands, line))
    return rows


def test_the_command_table_is_found():
    rows = command_rows(README.read_text(encoding="utf-8"))
    assert len(rows) >= 15 and all(cmds for _, cmds, _ in rows), [r[0] for r in rows if not r[1]]


@pytest.mark.parametrize("row", command_rows(README.read_text(encoding="utf-8")), ids=lambda r: r[0][:60])
def test_every_option_of_a_row_is_its_commands(row):
    _, commands, line = row
    root = build_parser()
    parsers = [p for c in commands for p in command_parsers(c, root)]
    assert parsers and root not in parsers, f"no subcommand found for {commands}"
    # a command's options, those of its subcommands, and the global ones (pssim -v)
    known = set().union(*(_options(p, deep=True) for p in parsers)) | _options(root, deep=False)
    missing = sorted(set(_OPTION.findall(line)) - known)
    assert missing == [], f"{commands}: README names options the parser lacks"


def test_every_option_the_readme_names_exists_somewhere():
    known = _options(build_parser(), deep=True)
    # a script's command (`python benchmarks/bench_render.py --frames 300`) names its own options
    text = "\n".join(_CODE.sub(lambda m: "" if re.search(r"\bpython\b|\.py\b", m.group(1)) else m.group(0), ln)
                     for ln in README.read_text(encoding="utf-8").splitlines()
                     if not re.match(r"\s*(\$ )?python ", ln))  # and so does a script's line in a code block
    missing = sorted(o for o in set(_OPTION.findall(text)) - known
                     if not (o.endswith("-") and any(k.startswith(o) for k in known)))  # `--tol-*`
    assert missing == []


def _exists(rel: str) -> bool:
    if any(ch in rel for ch in "*?["):
        return any(ROOT.glob(rel))
    return (ROOT / rel).exists()


def named_paths(text: str) -> list[str]:
    """Repository paths the README names (see the module docstring), as relative paths."""
    out = []
    for code in _CODE.findall(text):
        tok = code.split(":")[0].rstrip(".,;")
        if " " in tok or "$" in tok:
            continue
        if tok.split("/")[0] in TOP and "/" in tok:
            out.append(tok.rstrip("/"))
    layout = text.split("\n## Layout", 1)[1].split("\n## ", 1)[0] if "\n## Layout" in text else ""
    for bullet in re.split(r"\n- ", layout):
        codes = _CODE.findall(bullet)
        if not codes or not codes[0].endswith("/") or codes[0].rstrip("/") not in TOP:
            continue
        folder = codes[0].rstrip("/")
        for name in codes[1:]:
            if re.fullmatch(r"[\w.-]+/?", name) and ("." in name or name.endswith("/")):
                top = name.rstrip("/") in TOP  # "`urdf/`: ... `tests/`, `benchmarks/`."
                out.append(name.rstrip("/") if top else f"{folder}/{name.rstrip('/')}")
    return out


def _found(rel: str) -> bool:
    """``rel`` exists, or (a Layout name in a subfolder's parentheses: "`fast/` (... `_cknn.c`)")
    a file of its name one folder further down."""
    if _exists(rel):
        return True
    folder, _, name = rel.partition("/")
    return bool(name) and "/" not in name and any((ROOT / folder).glob(f"*/{name}"))


def test_the_readme_names_files_that_exist():
    names = named_paths(README.read_text(encoding="utf-8"))
    assert len(names) > 20
    missing = sorted({n for n in names if not _found(n)} - set(KNOWN_STALE))
    assert missing == []


def test_the_stale_list_only_lists_what_is_still_stale():
    names = set(named_paths(README.read_text(encoding="utf-8")))
    assert {n for n in KNOWN_STALE if n not in names or _found(n)} == set()


def test_the_checks_catch_a_planted_option_and_file():
    root = build_parser()
    validate = command_parsers("pssim validate --robot epuck", root)
    assert "--robot" in _options(validate[0], True) and "--motor-frobnicate" not in _options(validate[0], True)
    assert len(command_parsers("pssim reproduce calibrate\\|protocol", root)) == 2
    planted = "\n## Layout\n\n- `evaluation/`: `evaluate.py`, `validate.py` (a package now)\n\n## Next\n"
    assert [n for n in named_paths(planted) if not _found(n)] == ["evaluation/validate.py"]
