"""Layers, read from the source: every import statement of every file, lazy ones included.

- ``pssim`` (the core; ``pssim/cli/`` is the one top layer allowed to reach everything)
  imports none of pybullet, cv2, yourdfpy, lxml, matplotlib, robots, evaluation;
- ``robots`` imports no evaluation, cv2 or matplotlib.

Imports inside functions, ``try`` blocks and ``if TYPE_CHECKING``, ``__import__("x")`` and
``importlib.import_module("x")`` with a literal name all count. Relative imports are
resolved against the file's package.
"""

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

RULES = {  # layer: (folder, excluded sub-folders, forbidden top-level modules)
    "pssim": ("pssim", ("pssim/cli",), {"pybullet", "cv2", "yourdfpy", "lxml", "matplotlib", "robots", "evaluation"}),
    "robots": ("robots", (), {"evaluation", "cv2", "matplotlib"}),
}


def _module_of(path: Path, root: Path) -> list[str]:
    parts = list(path.relative_to(root).with_suffix("").parts)
    return parts[:-1] if parts[-1] == "__init__" else parts


def imports_of(path: Path, root: Path = ROOT) -> list[tuple[int, str]]:
    """(line, absolute dotted module) for every import in one file."""
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    package = _module_of(path, root)
    if path.name != "__init__.py":
        package = package[:-1]
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found += [(node.lineno, a.name) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package[:len(package) - (node.level - 1)] if node.level > 1 else package
                mod = ".".join(base + ([node.module] if node.module else []))
                if node.module is None:  # from . import x, y: each is a module of the package
                    found += [(node.lineno, f"{mod}.{a.name}") for a in node.names]
                    continue
            else:
                mod = node.module
            found.append((node.lineno, mod))
        elif isinstance(node, ast.Call):
            f = node.func
            name = f.attr if isinstance(f, ast.Attribute) else f.id if isinstance(f, ast.Name) else None
            if name in ("import_module", "__import__") and node.args:
                arg = node.args[0]
                if isinstance(arg, ast.Constant) and isinstance(arg.value, str):
                    found.append((node.lineno, arg.value))
    return found


def files_of(folder: str, exclude: tuple[str, ...] = (), root: Path = ROOT) -> list[Path]:
    out = []
    for p in sorted((root / folder).rglob("*.py")):
        rel = p.relative_to(root).as_posix()
        if any(rel == e or rel.startswith(e + "/") for e in exclude):
            continue
        out.append(p)
    return out


def violations(folder: str, exclude: tuple[str, ...], forbidden: set[str], root: Path = ROOT) -> list[str]:
    bad = []
    for p in files_of(folder, exclude, root):
        for line, mod in imports_of(p, root):
            if mod.split(".")[0] in forbidden:
                bad.append(f"{p.relative_to(root).as_posix()}:{line} imports {mod}")
    return bad


@pytest.mark.parametrize("layer", sorted(RULES))
def test_layer_imports(layer):
    folder, exclude, forbidden = RULES[layer]
    assert files_of(folder, exclude), f"no files found under {folder}/"
    assert violations(folder, exclude, forbidden) == []


def _import_statements(path: Path) -> list[tuple[int, str | None]]:
    """(line, module) of every ``import`` / ``from ... import`` statement that begins a logical
    line, read from the token stream (not the ast, so an independent reading): the module for an
    absolute import (each name of ``import a, b``), None for a relative one."""
    import io
    import tokenize

    skip = (tokenize.NL, tokenize.COMMENT, tokenize.INDENT, tokenize.DEDENT, tokenize.ENCODING)
    stmts, cur, at_start = [], None, True

    def finish(toks):
        if not toks:
            return
        line, words = toks[0].start[0], [t.string for t in toks]
        if words[0] == "from":
            mod = "".join(words[1:words.index("import")])
            stmts.append((line, None if mod.startswith(".") else mod))
            return
        name, taking = "", True
        for w in words[1:] + [","]:
            if w == ",":
                stmts.append((line, name))
                name, taking = "", True
            elif w == "as":
                taking = False
            elif taking:
                name += w

    for tok in tokenize.generate_tokens(io.StringIO(path.read_text(encoding="utf-8")).readline):
        if tok.type in skip:
            continue
        if tok.type in (tokenize.NEWLINE, tokenize.ENDMARKER) or tok.string == ";":
            finish(cur)
            cur, at_start = None, True
        elif at_start:
            at_start = False
            cur = [tok] if tok.type == tokenize.NAME and tok.string in ("import", "from") else None
        elif cur is not None:
            cur.append(tok)
    return stmts


def test_evaluation_files_parse_and_are_scanned():
    """evaluation is the top library layer (anything allowed), but its files must parse and be
    scanned: every import statement the token stream shows is among imports_of's findings, on
    its line and resolved (issue 27: ``isinstance(..., list)`` held for a scanner finding nothing)."""
    files = files_of("evaluation")
    verdicts = next(p for p in files if p.as_posix().endswith("evaluation/validate/verdicts.py"))
    assert {"numpy", "math", "evaluation.validate.common"} <= {m for _, m in imports_of(verdicts)}
    total = 0
    for p in files:
        found = imports_of(p)
        for line, mod in _import_statements(p):
            total += 1
            if mod is None:  # relative: resolved against the package, so absolute and under evaluation
                got = [m for ln, m in found if ln == line]
                assert got and all(m.split(".")[0] == "evaluation" for m in got), (p, line, got)
            else:
                assert (line, mod) in found, (p, line, mod)
    assert total > 100


def test_the_token_reading_of_import_statements(tmp_path):
    path = tmp_path / "m.py"
    path.write_text('import a.b as c, d\nfrom .x import (y,\n    z)\nif 1:\n    from e.f import g; import h\n'
                    '"""\nimport q\n"""\nraise ValueError from None\n')
    assert _import_statements(path) == [(1, "a.b"), (1, "d"), (2, None), (5, "e.f"), (5, "h")]


def test_the_cli_is_excluded_and_nothing_else():
    core = {p.relative_to(ROOT).as_posix() for p in files_of("pssim", RULES["pssim"][1])}
    assert not any(f.startswith("pssim/cli/") for f in core)
    assert "pssim/rollout.py" in core and "pssim/baselines/vicsek.py" in core


# -- the checker itself ------------------------------------------------------------------
PLANTED = '''
"""a module that looks clean at import time"""
import numpy as np
from . import metrics


def later():
    import matplotlib.pyplot as plt  # lazy
    return plt


def later_still():
    try:
        from robots.world import PyBulletWorld
    except ImportError:
        PyBulletWorld = None
    return PyBulletWorld


def by_name():
    import importlib
    return importlib.import_module("cv2"), __import__("evaluation.validate")


class K:
    def m(self):
        from ..evaluation import demo  # relative, above the package
        return demo
'''


def test_checker_catches_planted_lazy_imports(tmp_path):
    pkg = tmp_path / "pssim"
    (pkg / "sub").mkdir(parents=True)
    (pkg / "__init__.py").write_text("")
    (pkg / "sub" / "__init__.py").write_text("")
    (pkg / "sub" / "sneaky.py").write_text(PLANTED)
    (pkg / "cli").mkdir()
    (pkg / "cli" / "main.py").write_text("import matplotlib\n")  # the top layer may
    mods = {m for _, m in imports_of(pkg / "sub" / "sneaky.py", tmp_path)}
    assert {"numpy", "pssim.sub.metrics", "matplotlib.pyplot", "robots.world", "importlib", "cv2",
            "evaluation.validate", "pssim.evaluation"} <= mods
    bad = violations("pssim", ("pssim/cli",), RULES["pssim"][2], tmp_path)
    assert [b.split(" imports ")[1] for b in bad] == ["matplotlib.pyplot", "robots.world", "cv2",
                                                      "evaluation.validate"]
    assert all(b.startswith("pssim/sub/sneaky.py:") for b in bad)


def test_relative_imports_resolve_against_the_package(tmp_path):
    (tmp_path / "robots").mkdir()
    (tmp_path / "robots" / "__init__.py").write_text("from .world import W\nfrom . import spec\n")
    (tmp_path / "robots" / "world.py").write_text("from .errors import E\nfrom ..evaluation import x\n")
    assert [m for _, m in imports_of(tmp_path / "robots" / "__init__.py", tmp_path)] == ["robots.world",
                                                                                       "robots.spec"]
    assert [m for _, m in imports_of(tmp_path / "robots" / "world.py", tmp_path)] == ["robots.errors", "evaluation"]
    assert violations("robots", (), RULES["robots"][2], tmp_path) == ["robots/world.py:2 imports evaluation"]


def test_importing_every_core_module_loads_no_heavy_layer():
    """At run time too (a transitive import through a third-party package would show here)."""
    import subprocess
    import sys

    mods = [".".join(_module_of(p, ROOT)) for p in files_of("pssim", RULES["pssim"][1])
            if p.name != "__main__.py"]
    code = ("import sys\n" + "".join(f"import {m}\n" for m in mods) +
            f"bad = sorted(m for m in sys.modules if m.split('.')[0] in {sorted(RULES['pssim'][2])!r})\n"
            "print(','.join(bad))\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, cwd=ROOT)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "", f"core modules pulled in: {out.stdout.strip()}"
