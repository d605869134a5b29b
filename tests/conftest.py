import pytest

from pssim.policy import Policy, target_seeking_H  # noqa: F401  (re-exported for tests)


@pytest.fixture
def seeking_policy() -> Policy:
    return Policy(target_seeking_H())


def _missing_declared_dependencies(pyproject=None) -> list[str]:
    """Every distribution named in pyproject's optional extras that is not installed, with its extra.

    The suite runs with every extra installed (``pip install -e ".[all]"``); a missing one is
    a broken install and must fail the run, not skip the tests that need it.
    """
    import re
    import tomllib
    from importlib import metadata
    from pathlib import Path

    pyproject = Path(__file__).parents[1] / "pyproject.toml" if pyproject is None else Path(pyproject)
    extras = tomllib.loads(pyproject.read_text())["project"]["optional-dependencies"]
    missing = []
    for extra, reqs in extras.items():
        for req in reqs:
            m = re.match(r"\s*([A-Za-z0-9_.-]+)(?:\[([^\]]*)\])?", req)
            names = [m.group(1)] if m.group(1) != "pssim" else []
            if m.group(1) == "dask" and m.group(2):  # dask[distributed] installs the distributed package
                names += [x.strip() for x in m.group(2).split(",")]
            for name in names:
                try:
                    metadata.version(name)
                except metadata.PackageNotFoundError:
                    missing.append(f"{name} (extra '{extra}')")
    return missing


def check_declared_dependencies(pyproject=None) -> None:
    """Stop the session with one line naming each missing package and its extra."""
    missing = _missing_declared_dependencies(pyproject)
    if missing:
        raise pytest.UsageError(f"declared dependencies not installed: {', '.join(missing)}; "
                                f"run pip install -e \".[all]\"")


def pytest_sessionstart(session):
    check_declared_dependencies()


def _c_paths() -> list[str]:
    """The compiled kernels' paths this CPU runs: "portable", and "avx2" where it has AVX2."""
    from pssim.fast import cknn

    paths = ["portable"] + (["avx2"] if cknn.set_isa("avx2") == "avx2" else [])
    cknn.set_isa()
    return paths


@pytest.fixture(params=_c_paths())
def c_path(request):
    """Each compiled path in turn (pssim.fast.cknn.set_isa), the best one restored after."""
    from pssim.fast import cknn

    assert cknn.set_isa(request.param) == request.param
    yield request.param
    cknn.set_isa()
