"""A missing declared dependency fails the run (conftest), it does not skip tests."""
import subprocess
import sys
from pathlib import Path

from conftest import _missing_declared_dependencies


def test_every_declared_extra_is_installed():
    assert _missing_declared_dependencies() == []


def test_the_check_names_a_missing_package_and_its_extra(tmp_path):
    (tmp_path / "pyproject.toml").write_text(
        '[project]\nname = "x"\n[project.optional-dependencies]\n'
        'physics = ["pybullet>=3", "no-such-package-pssim-test>=1"]\ncluster = ["dask[distributed]>=2024.1"]\n'
        'all = ["pssim[physics,cluster]"]\n')
    assert _missing_declared_dependencies(tmp_path / "pyproject.toml") == [
        "no-such-package-pssim-test (extra 'physics')"]


def test_a_missing_package_stops_the_session_with_one_line(tmp_path):
    real = Path(__file__).with_name("conftest.py")
    (tmp_path / "tests").mkdir()
    (tmp_path / "tests" / "conftest.py").write_text(
        "import importlib.util\n"
        f"spec = importlib.util.spec_from_file_location('real_conftest', {str(real)!r})\n"
        "mod = importlib.util.module_from_spec(spec)\nspec.loader.exec_module(mod)\n\n"
        "def pytest_sessionstart(session):\n"
        f"    mod.check_declared_dependencies({str(tmp_path / 'pyproject.toml')!r})\n")
    (tmp_path / "tests" / "test_x.py").write_text("def test_x():\n    pass\n")
    (tmp_path / "pyproject.toml").write_text(
        '[project]\nname = "x"\n[project.optional-dependencies]\nvideo = ["no-such-package-pssim-test"]\n')
    out = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", str(tmp_path / "tests")],
                         capture_output=True, text=True, cwd=tmp_path, timeout=120)
    assert out.returncode != 0
    assert "no-such-package-pssim-test (extra 'video')" in out.stderr
    assert "passed" not in out.stdout


def _skips_on_imports(path: Path) -> list[str]:
    """importorskip calls, and skipif marks whose condition looks for a module, in one test file."""
    import ast

    found = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Call):
            f = node.func
            name = f.attr if isinstance(f, ast.Attribute) else getattr(f, "id", None)
            if name == "importorskip":
                found.append(f"{path.name}:{node.lineno} importorskip")
            elif name == "skipif" and node.args:
                cond = ast.unparse(node.args[0])
                if any(w in cond for w in ("find_spec", "import", "_HAS", "has_", "available")):
                    found.append(f"{path.name}:{node.lineno} skipif({cond})")
    return found


def test_no_test_skips_on_a_missing_package():
    """Every extra is installed where the suite runs: a missing one must fail, not skip quietly."""
    here = Path(__file__).parent
    found = [hit for p in sorted(here.glob("test_*.py")) if p.name != Path(__file__).name
             for hit in _skips_on_imports(p)]
    assert found == [], "replace with plain imports (conftest fails loudly on a missing extra): " + "; ".join(found)


def test_the_skip_finder_finds_planted_skips(tmp_path):
    f = tmp_path / "test_planted.py"
    f.write_text("import importlib.util\nimport pytest\ncv2 = pytest.importorskip('cv2')\n\n"
                 "@pytest.mark.skipif(importlib.util.find_spec('pybullet') is None, reason='x')\n"
                 "def test_a():\n    pass\n\n@pytest.mark.skipif(True, reason='root')\ndef test_b():\n    pass\n")
    assert _skips_on_imports(f) == ["test_planted.py:3 importorskip",
                                    "test_planted.py:5 skipif(importlib.util.find_spec('pybullet') is None)"]
