"""Drop numba's on-disk cache of pssim's kernels when any of their sources changed.

numba (0.68) keys a cached kernel on its *own* file's modification time and size only. A
kernel that calls or inlines functions of another file (``episode_loop`` calls
:mod:`pssim.fast.step` and :mod:`pssim.fast.knn`; the perception models call
``pssim.fast.step.noisy_state``) keeps its old machine code after that other file is
edited or upgraded: silently wrong results. :func:`refresh_stale_caches` stamps every cache
folder of these sources with a digest of all of them and clears the folder's ``.nbi`` /
``.nbc`` files when the stamp does not match, so the next call recompiles.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

STAMP = "pssim-kernel-sources.sha256"
_HERE = Path(__file__).resolve().parent
#: the source folders whose kernels call across files (pssim/envs' percepts call
#: pssim.fast.step.percept_all), and the files that digest covers
SOURCE_DIRS = (_HERE, _HERE.parent, _HERE.parent / "envs")
SOURCES = tuple(sorted(_HERE.glob("*.py"))) + (_HERE.parent / "perception.py",)


def sources_digest(files=SOURCES) -> str:
    h = hashlib.sha256()
    try:
        import numba

        h.update(numba.__version__.encode())
    except ImportError:  # pragma: no cover - numba is a core dependency
        pass
    for f in files:
        try:
            data = Path(f).read_bytes()
        except OSError:
            continue
        h.update(Path(f).name.encode() + b"\0" + data)
    return h.hexdigest()


def cache_dirs(source_dir: Path, cache_root: str | None = None) -> list[Path]:
    """Where numba caches the kernels of ``source_dir``: ``__pycache__`` beside the sources,
    and with ``NUMBA_CACHE_DIR`` (``cache_root``) its subfolder for that source folder
    (numba's ``_CacheLocator.get_suitable_cache_subpath`` naming)."""
    out = [source_dir / "__pycache__"]
    root = cache_root if cache_root is not None else os.environ.get("NUMBA_CACHE_DIR")
    if root:
        sub = os.path.abspath(source_dir)
        out.append(Path(root) / f"{os.path.split(sub)[-1]}_{hashlib.sha1(sub.encode()).hexdigest()}")
    return out


def _write_stamp(d: Path, digest: str) -> None:
    tmp = d / f".{STAMP}.{os.getpid()}"
    tmp.write_text(digest + "\n")
    os.replace(tmp, d / STAMP)


def refresh_stale_caches(cache_root: str | None = None, digest: str | None = None,
                         source_dirs=SOURCE_DIRS) -> list[Path]:
    """Clear the kernel caches whose stamp is not today's digest; returns the folders cleared."""
    digest = digest or sources_digest()
    cleared = []
    for src in source_dirs:
        for d in cache_dirs(Path(src), cache_root):
            stamp = d / STAMP
            if not d.is_dir():  # nothing cached yet: stamp the folder numba is about to fill
                try:
                    d.mkdir(parents=True, exist_ok=True)
                    _write_stamp(d, digest)
                except OSError:
                    pass
                continue
            try:
                if stamp.read_text().strip() == digest:
                    continue
            except OSError:
                pass
            try:
                for f in list(d.glob("*.nbi")) + list(d.glob("*.nbc")):
                    f.unlink(missing_ok=True)
                _write_stamp(d, digest)
                cleared.append(d)
            except OSError:  # a read-only install: numba cannot write there either
                continue
    return cleared
