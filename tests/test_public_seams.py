"""Modules meet at public names (issue 27): no module of a package takes another module's
``_private`` name, a package's private module (``robots/_pb.py``) is its own, and no module
reaches into the private attributes of a class or module defined in another file.

Read from the source of every file of every package (``pssim``, ``robots``, ``evaluation``),
lazy imports included. Within one file anything goes; within a package, its private *modules*
(``_pb``, ``_deps``, ``_shared``) may be imported by its own modules, but their private names
may not. :data:`ALLOWED` lists, with the reason, what is tolerated today; it may only shrink.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("pssim", "robots", "evaluation")

#: (importing file, or a folder ending in "/", module, private name): tolerated today because
#: the importing file (or the module that would have to export the name publicly) belongs to
#: someone else right now. Remove an entry when its files are free; never add one for new code.
ALLOWED: set = set()


#: (reading file, private attribute): reach-ins tolerated today, on the same terms as ALLOWED.
ATTRIBUTES_ALLOWED: set = set()


def allowed(file: str, module: str, name: str) -> tuple[str, str, str] | None:
    """The :data:`ALLOWED` entry that covers one finding, or None."""
    for entry in ALLOWED:
        where, mod, nm = entry
        if (file == where or (where.endswith("/") and file.startswith(where))) and (mod, nm) == (module, name):
            return entry
    return None


def _private(name: str) -> bool:
    return name.startswith("_") and not name.startswith("__")


def package_files(root: Path = ROOT) -> list[Path]:
    return sorted(p for pkg in PACKAGES for p in (root / pkg).rglob("*.py"))


def _module(path: Path, root: Path) -> list[str]:
    parts = list(path.relative_to(root).with_suffix("").parts)
    return parts[:-1] if parts[-1] == "__init__" else parts


def _resolve(node: ast.ImportFrom, path: Path, root: Path) -> str:
    if not node.level:
        return node.module or ""
    package = _module(path, root) if path.name == "__init__.py" else _module(path, root)[:-1]
    base = package[:len(package) - (node.level - 1)] if node.level > 1 else package
    return ".".join(base + ([node.module] if node.module else []))


def _private_module_owner(module: str) -> str | None:
    """The package that owns the first private module of a dotted name (``robots`` for
    ``robots._pb``), or None when no part is private."""
    parts = module.split(".")
    for i, part in enumerate(parts):
        if _private(part):
            return ".".join(parts[:i])
    return None


def import_findings(path: Path, root: Path = ROOT) -> list[tuple[str, str, str, int]]:
    """(file, module, private name or "" for a private module, line) of every private import
    of one file that crosses a module (or, for a private module, its package)."""
    rel = path.relative_to(root).as_posix()
    here = ".".join(_module(path, root))
    here_pkg = ".".join(_module(path, root) if path.name == "__init__.py" else _module(path, root)[:-1])
    out = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"), filename=str(path))):
        mods: list[tuple[str, list[str]]] = []
        if isinstance(node, ast.Import):
            mods = [(a.name, []) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            mod = _resolve(node, path, root)
            if node.module is None:  # from . import x: x is a module of the package
                mods = [(f"{mod}.{a.name}", []) for a in node.names]
            else:
                mods = [(mod, [a.name for a in node.names])]
        for mod, names in mods:
            if mod.split(".")[0] not in PACKAGES or mod == here:
                continue
            owner = _private_module_owner(mod)
            if owner is not None and not (here_pkg == owner or here_pkg.startswith(owner + ".")):
                out.append((rel, mod, "", node.lineno))
            out += [(rel, mod, n, node.lineno) for n in names if _private(n)]
    return out


def _definitions(files: list[Path]) -> dict[str, set[str]]:
    """private name -> the files that define it: module-level defs, classes and assignments,
    and ``self._x = ...`` attributes."""
    where: dict[str, set[str]] = {}
    for p in files:
        tree = ast.parse(p.read_text(encoding="utf-8"), filename=str(p))
        names = set()
        for node in tree.body:
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
                names.add(node.name)
            elif isinstance(node, (ast.Assign, ast.AnnAssign)):
                for t in node.targets if isinstance(node, ast.Assign) else [node.target]:
                    names |= {n.id for n in ast.walk(t) if isinstance(n, ast.Name)}
        for node in ast.walk(tree):
            if (isinstance(node, ast.Attribute) and isinstance(node.ctx, ast.Store)
                    and isinstance(node.value, ast.Name) and node.value.id == "self"):
                names.add(node.attr)
        for n in names:
            if _private(n):
                where.setdefault(n, set()).add(p.as_posix())
    return where


def attribute_findings(files: list[Path], root: Path = ROOT) -> list[str]:
    """``obj._name`` (obj not ``self``/``cls``) where ``_name`` is defined only in other files of
    the packages: a reach into another module's or class's privates (``world._v``)."""
    where = _definitions(files)
    out = []
    for p in files:
        for node in ast.walk(ast.parse(p.read_text(encoding="utf-8"), filename=str(p))):
            if not (isinstance(node, ast.Attribute) and _private(node.attr)):
                continue
            if isinstance(node.value, ast.Name) and node.value.id in ("self", "cls"):
                continue
            owners = where.get(node.attr, set())
            if owners and p.as_posix() not in owners:
                out.append(f"{p.relative_to(root).as_posix()}:{node.lineno} reads {ast.unparse(node)} "
                           f"(defined in {', '.join(sorted(Path(o).relative_to(root).as_posix() for o in owners))})")
    return out


def test_every_package_is_scanned():
    files = package_files()
    for pkg in PACKAGES:
        assert any(p.relative_to(ROOT).parts[0] == pkg for p in files), pkg


def test_no_private_name_is_imported_across_modules():
    found = [f for p in package_files() for f in import_findings(p)]
    bad = [f"{file}:{line} imports {mod}{'.' + name if name else ''}" for file, mod, name, line in found
           if allowed(file, mod, name) is None]
    assert bad == []


def test_the_allow_list_only_lists_what_is_still_there():
    used = {allowed(file, mod, name) for p in package_files() for file, mod, name, _ in import_findings(p)}
    assert ALLOWED - used == set(), "drop these entries: the imports are gone"


def _attribute_key(finding: str) -> tuple[str, str]:
    where, _, rest = finding.partition(" reads ")
    return where.split(":")[0], rest.split(" ")[0].rsplit(".", 1)[-1]


def test_no_module_reads_another_files_private_attributes():
    found = attribute_findings(package_files())
    assert [f for f in found if _attribute_key(f) not in ATTRIBUTES_ALLOWED] == []
    present = {e for e in ATTRIBUTES_ALLOWED if (ROOT / e[0]).exists()}  # an uncommitted file may be absent
    assert present - {_attribute_key(f) for f in found} == set(), "drop these entries: the reads are gone"


@pytest.mark.parametrize("source, expect", [
    ("from robots._pb import pb\n", [("pssim.cli.x", "robots._pb", "")]),
    ("import robots._pb\n", [("pssim.cli.x", "robots._pb", "")]),
    ("from evaluation.validate import _job\n", [("pssim.cli.x", "evaluation.validate", "_job")]),
    ("from .common import _number\n", [("pssim.cli.x", "pssim.cli.common", "_number")]),
    ("def f():\n    from ..fast.knn import _knn_grid_all\n", [("pssim.cli.x", "pssim.fast.knn", "_knn_grid_all")]),
    ("from .common import number\nimport numpy._core\n", []),
])
def test_the_checker_finds_planted_reach_ins(tmp_path, source, expect):
    pkg = tmp_path / "pssim" / "cli"
    pkg.mkdir(parents=True)
    (pkg / "x.py").write_text(source)
    got = [(".".join(Path(f).with_suffix("").parts), m, n) for f, m, n, _ in import_findings(pkg / "x.py", tmp_path)]
    assert got == expect


def test_a_private_module_is_its_own_packages(tmp_path):
    pkg = tmp_path / "robots"
    pkg.mkdir()
    (pkg / "world.py").write_text("from ._pb import pb\n")
    assert import_findings(pkg / "world.py", tmp_path) == []


def test_the_checker_finds_a_planted_attribute_reach_in(tmp_path):
    (tmp_path / "robots").mkdir()
    world = tmp_path / "robots" / "world.py"
    world.write_text("class W:\n    def __init__(self):\n        self._v = 1\n        self.v = self._v\n")
    calib = tmp_path / "robots" / "calibrate.py"
    calib.write_text("def f(world, tree):\n    return world._v, tree._ElementTree\n")
    found = attribute_findings([world, calib], tmp_path)
    assert len(found) == 1 and "world._v" in found[0] and "robots/world.py" in found[0]
