"""numba keys a cached kernel on its own file only; pssim clears its kernel caches when any of
their sources changed (pssim.fast.cache), so an edited or upgraded step.py cannot leave an
episode_loop compiled against the old one."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

from pssim.fast.cache import STAMP, cache_dirs, refresh_stale_caches, sources_digest

ROOT = Path(__file__).resolve().parents[1]


def _fake_cache(d: Path) -> list[Path]:
    d.mkdir(parents=True)
    files = [d / "episode.episode_loop-25.py311.nbi", d / "episode.episode_loop-25.py311.1.nbc"]
    for f in files:
        f.write_bytes(b"old machine code")
    return files


def test_a_changed_source_clears_the_cache_and_an_unchanged_one_keeps_it(tmp_path):
    src = tmp_path / "src"
    src.mkdir()
    files = _fake_cache(src / "__pycache__")
    assert refresh_stale_caches(cache_root="", digest="A", source_dirs=[src]) == [src / "__pycache__"]
    assert not any(f.exists() for f in files)
    assert (src / "__pycache__" / STAMP).read_text().strip() == "A"
    files = [f for f in files]
    for f in files:
        f.write_bytes(b"new machine code")
    assert refresh_stale_caches(cache_root="", digest="A", source_dirs=[src]) == []
    assert all(f.exists() for f in files)
    assert refresh_stale_caches(cache_root="", digest="B", source_dirs=[src]) == [src / "__pycache__"]
    assert not any(f.exists() for f in files)


def test_a_first_run_stamps_the_folder_it_will_fill(tmp_path):
    """Without that, the second run would find caches without a stamp and clear them."""
    src = tmp_path / "src"
    src.mkdir()
    assert refresh_stale_caches(cache_root="", digest="A", source_dirs=[src]) == []
    assert (src / "__pycache__" / STAMP).read_text().strip() == "A"
    files = [src / "__pycache__" / "k.f-1.py311.nbi"]
    files[0].write_bytes(b"fresh")
    assert refresh_stale_caches(cache_root="", digest="A", source_dirs=[src]) == []
    assert files[0].exists()


def test_numba_cache_dir_layout_is_covered(tmp_path):
    src = tmp_path / "pkg" / "fast"
    src.mkdir(parents=True)
    d = cache_dirs(src, str(tmp_path / "nbc"))[1]
    assert d.parent == tmp_path / "nbc" and d.name.startswith("fast_")
    files = _fake_cache(d)
    refresh_stale_caches(cache_root=str(tmp_path / "nbc"), digest="X", source_dirs=[src])
    assert not any(f.exists() for f in files)


def test_the_digest_covers_every_kernel_source(tmp_path):
    a = tmp_path / "a.py"
    b = tmp_path / "b.py"
    a.write_text("x = 1\n")
    b.write_text("y = 1\n")
    d0 = sources_digest([a, b])
    b.write_text("y = 2\n")
    assert sources_digest([a, b]) != d0


def test_numba_really_reuses_a_stale_kernel_without_the_refresh(tmp_path):
    """The reason for all this: edit only the callee's file, and numba's cache of the caller
    still returns the old result; pssim's refresh makes it recompile."""
    pkg = tmp_path / "demo"
    pkg.mkdir()
    (pkg / "callee.py").write_text("from numba import njit\n@njit(cache=True)\ndef f(x):\n    return x + 1\n")
    (pkg / "caller.py").write_text("from numba import njit\nfrom callee import f\n"
                                   "@njit(cache=True)\ndef g(x):\n    return f(x)\n")
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "nbc"), "PYTHONPATH": f"{pkg}{os.pathsep}{ROOT}"}
    run = [sys.executable, "-c", "from caller import g; print(g(1))"]
    assert subprocess.run(run, capture_output=True, text=True, env=env).stdout.strip() == "2"
    (pkg / "callee.py").write_text("from numba import njit\n@njit(cache=True)\ndef f(x):\n    return x + 100\n")
    stale = subprocess.run(run, capture_output=True, text=True, env=env).stdout.strip()
    assert stale == "2"  # numba's own behaviour: the caller's cache is still used
    fixed = [sys.executable, "-c",
             "from pathlib import Path; from pssim.fast.cache import refresh_stale_caches, sources_digest\n"
             f"p = Path({str(pkg)!r}); refresh_stale_caches(digest=sources_digest(sorted(p.glob('*.py'))), "
             "source_dirs=[p])\nfrom caller import g; print(g(1))"]
    assert subprocess.run(fixed, capture_output=True, text=True, env=env).stdout.strip() == "101"


def test_every_folder_whose_kernels_call_the_fast_path_is_refreshed():
    """A folder with numba kernels that import pssim.fast (whose cached code inlines or links the fast
    path's functions) must be among the folders refresh_stale_caches clears: pssim/envs joined it."""
    from pathlib import Path

    from pssim.fast import cache

    root = Path(cache.__file__).resolve().parents[1]  # pssim/
    need = set()
    for f in root.rglob("*.py"):
        text = f.read_text()
        if "@njit" in text and ("from .fast" in text or "from ..fast" in text or "from ." in text and
                                f.parent == root / "fast"):
            need.add(f.parent)
    assert root / "envs" in need
    assert need <= {Path(d) for d in cache.SOURCE_DIRS}, sorted(map(str, need - set(cache.SOURCE_DIRS)))
