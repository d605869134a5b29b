"""Small file helpers shared by every layer: atomic writes, JSON of numpy values, output
folders and CSV files.

API (stable; every command's output goes through these two)::

    from pssim.fileio import prepare_output_dir, write_csv, OutputDirError

    out = prepare_output_dir(out, force=False, error=OutputDirError, command="evaluate",
                             owned=("summary.json", "per_seed.csv", "figures"))
    write_csv(out / "table.csv", rows)                       # list of dicts: columns in first-seen order
    write_csv(path, [[1, 2.5]], fields=["a", "b"])           # or rows as sequences with a header
    write_csv(path, [[3, 4.5]], fields=["a", "b"], append=True)  # one more row (a log)

Output folders (:func:`prepare_output_dir`), the same rules for every command:

- absent or empty: created, and marked as pssim's (a ``.pssim-output.json`` file naming the
  command);
- a file: ``output path X exists and is not a folder``;
- not empty, without ``force``: ``output folder X exists and is not empty; choose another or
  use --force``;
- not empty, with ``force``, marked as pssim's: the entries named in ``owned`` (file or
  folder names, ``fnmatch`` patterns: what this command writes) are removed; nothing else is
  touched;
- not empty, with ``force``, not marked (a folder of yours): refused if any entry named in
  ``owned`` is there (``... holds NAME, which pssim did not write; refusing to overwrite it
  even with --force``); otherwise pssim writes beside your files and never touches them.

Every error is ``error(one line)`` (a :class:`pssim.errors.PssimError`: exit status 2 on the
command line). Call it after the arguments are validated and before anything is written.
"""

from __future__ import annotations

import csv
import fnmatch
import json
import os
import shutil
from pathlib import Path
from typing import Any, Iterable, Mapping, Sequence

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


#: the file that marks a folder as written by pssim (JSON: format, command, pssim version)
MARKER = ".pssim-output.json"


def is_pssim_output(out: str | Path) -> bool:
    """Whether ``out`` carries pssim's output marker."""
    return (Path(out) / MARKER).is_file()


def prepare_output_dir(out: str | Path, force: bool = False, error: type[PssimError] = OutputDirError, *,
                       command: str = "output", owned: Sequence[str] | None = None,
                       known_pssim: bool = False) -> Path:
    """Create or check the output folder ``out`` (rules in the module docstring); returns it as a Path.

    ``owned``: names (``fnmatch`` patterns) of the files and folders this command writes into
    ``out``. ``None`` (not recommended) skips the collision check on an unmarked folder.
    """
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise error(f"output path {out} exists and is not a folder")
    entries = [p for p in out.iterdir() if p.name != MARKER] if out.is_dir() else []
    if entries:
        if not force:
            raise error(f"output folder {out} exists and is not empty; choose another or use --force")
        mine = [p for p in entries if any(fnmatch.fnmatchcase(p.name, pat) for pat in (owned or ()))]
        if not (known_pssim or is_pssim_output(out)):
            if mine:
                raise error(f"output folder {out} holds {mine[0].name}, which pssim did not write; refusing to "
                            "overwrite it even with --force")
        else:
            try:
                for p in mine:
                    if p.is_dir() and not p.is_symlink():
                        shutil.rmtree(p)
                    else:
                        p.unlink()
            except OSError as exc:
                raise error(f"cannot clear {out}: {exc.strerror}") from None
    try:
        out.mkdir(parents=True, exist_ok=True)
        from . import __version__
        atomic_write_text(out / MARKER, json.dumps({"format": "pssim-output", "command": command,
                                                     "pssim_version": __version__}) + "\n")
    except OSError as exc:
        raise error(f"cannot create output folder {out}: {exc.strerror}") from None
    return out


def _cell(val: Any) -> Any:
    return "" if val is None else val


def write_csv(path: str | Path, rows: Iterable[Mapping[str, Any] | Sequence[Any]],
              fields: Sequence[str] | None = None, *, append: bool = False) -> None:
    """Write rows as CSV; the one CSV writer of pssim.

    Rows are dicts (columns ``fields``, or every key with a scalar value in first-seen order;
    missing keys and None are empty cells) or sequences (then ``fields`` is the header).
    Values are written as ``str`` (floats round-trip; format them first for fewer digits).
    A new file is written atomically (never half a file); ``append=True`` adds the rows to an
    existing file (the header only when the file is new or empty), flushed at return.
    No rows and no fields: an empty file.
    """
    path = Path(path)
    rows = list(rows)
    if fields is None:
        keys: list[str] = []
        for r in rows:
            if not isinstance(r, Mapping):
                raise TypeError("write_csv: rows that are not dicts need fields")
            for k, v in r.items():
                if k not in keys and not isinstance(v, (list, tuple, dict)):
                    keys.append(k)
        fields = keys
    fields = list(fields)

    def emit(fh, header: bool) -> None:
        w = csv.writer(fh)
        if header and fields:
            w.writerow(fields)
        for r in rows:
            w.writerow([_cell(r.get(k)) for k in fields] if isinstance(r, Mapping) else [_cell(v) for v in r])

    if append:
        new = not path.exists() or path.stat().st_size == 0
        with open(path, "a", newline="", encoding="utf-8") as fh:
            emit(fh, new)
            fh.flush()
        return
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}")
    with open(tmp, "w", newline="", encoding="utf-8") as fh:
        emit(fh, True)
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, path)
