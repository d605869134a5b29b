"""Every package folder is listed in pyproject.toml, so a non-editable install ships it."""
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_all_packages_listed():
    cfg = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    listed = set(cfg["packages"])
    found = {".".join(p.parent.relative_to(ROOT).parts) for top in ("pssim", "robots", "evaluation")
             for p in (ROOT / top).rglob("__init__.py")}
    assert found <= listed, f"missing from pyproject packages: {sorted(found - listed)}"
    assert cfg["package-dir"]["robots.urdf"] == "urdf"
    assert (ROOT / "pssim" / "data" / "default_policy.json").exists()
