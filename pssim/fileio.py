"""Small file helpers shared by every layer: atomic writes, JSON of numpy values, output folders."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np

from .errors import PssimError


class OutputDirError(PssimError):
    """An output folder exists with content, is a file, or cannot be created."""


def atomic_write_text(path: str | Path, text: str) -> None:
    """Write a file via a temporary sibling and ``os.replace``, so readers never see half a file."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}")
    with open(tmp, "w", encoding="utf-8") as fh:
        fh.write(text)
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, path)


def json_default(o: Any) -> Any:
    """``json.dumps(default=...)`` for numpy scalars and arrays, paths and sets."""
    if isinstance(o, np.integer):
        return int(o)
    if isinstance(o, np.floating):
        return float(o)
    if isinstance(o, np.bool_):
        return bool(o)
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, Path):
        return str(o)
    if isinstance(o, (set, frozenset)):
        return sorted(o)
    raise TypeError(f"not JSON serialisable: {type(o).__name__}")


def prepare_output_dir(out: str | Path, force: bool = False, error: type[PssimError] = OutputDirError) -> Path:
    """Create ``out``; refuse a file, or a non-empty folder unless ``force`` (files in it may then be overwritten)."""
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise error(f"output path {out} exists and is not a folder")
    if out.exists() and any(out.iterdir()) and not force:
        raise error(f"output folder {out} exists and is not empty; choose another or use --force")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise error(f"cannot create output folder {out}: {exc.strerror}") from None
    return out
