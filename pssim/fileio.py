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
import math
import os
import shutil
from pathlib import Path
from typing import Any, Iterable, Mapping, Sequence

import numpy as np

from .errors import PssimError


class OutputDirError(PssimError):
    """An output folder exists with content, is a file, or cannot be created."""


class WriteError(PssimError):
    """A file could not be written (disk full, read-only folder, ...): one line naming it."""


#: the lock file of an output folder in use (:mod:`pssim.folderlock`); not content of the folder
LOCK_NAME = ".pssim-lock"


def _fsync_dir(folder: Path, path: Path) -> None:
    """Make a rename in ``folder`` durable (where the platform allows opening a folder and its
    file system syncs folders; a real failure to sync is a :class:`WriteError` naming ``path``)."""
    import errno

    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError as exc:
        if exc.errno not in (errno.EINVAL, errno.EBADF, errno.ENOTSUP, errno.EACCES):
            raise _write_error(path, exc) from None
    finally:
        os.close(fd)


def _write_error(path: Path, exc: OSError) -> WriteError:
    return WriteError(f"cannot write {path}: {exc.strerror or exc.__class__.__name__}")


def durable_replace(write, path: str | Path, mode: str = "w", **open_kw) -> None:
    """Write ``path`` durably: ``write(fh)`` into a temporary sibling, flush, fsync, rename it
    over ``path``, fsync the folder. On any OSError the temporary file is removed and a
    :class:`WriteError` names ``path``; ``path`` itself is never left half written."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}")
    try:
        with open(tmp, mode, **open_kw) as fh:
            write(fh)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except OSError as exc:
        try:
            tmp.unlink()
        except OSError:
            pass
        raise _write_error(path, exc) from None
    _fsync_dir(path.parent, path)


def atomic_write_text(path: str | Path, text: str) -> None:
    """Write a file via a temporary sibling and ``os.replace``, so readers never see half a file
    (fsynced, the rename too; :func:`durable_replace`)."""
    durable_replace(lambda fh: fh.write(text), path, "w", encoding="utf-8")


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
    entries = [p for p in out.iterdir() if p.name not in (MARKER, LOCK_NAME)] if out.is_dir() else []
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
        try:
            new = not path.exists() or path.stat().st_size == 0
            with open(path, "a", newline="", encoding="utf-8") as fh:
                emit(fh, new)
                fh.flush()
                os.fsync(fh.fileno())
        except OSError as exc:
            raise _write_error(path, exc) from None
        return
    durable_replace(lambda fh: emit(fh, True), path, "w", newline="", encoding="utf-8")


# -- bounded reading of untrusted input files --------------------------------------------------
#: the default largest input file pssim reads whole (policy JSON, stress run files): 16 MiB
MAX_INPUT_BYTES = 16 * 1024 * 1024
#: the deepest nesting of arrays and objects accepted in an input JSON file (a policy file
#: nests 4 deep; its free-form provenance may hold a configuration)
MAX_JSON_DEPTH = 64
#: the most digits of an integer literal accepted in an input JSON file
MAX_JSON_INT_DIGITS = 100


def byte_limit(env: str, default: int = MAX_INPUT_BYTES, error: type[PssimError] = PssimError) -> int:
    """The size cap named by environment variable ``env`` (bytes, an integer >= 1), else ``default``."""
    text = os.environ.get(env)
    if text is None or not text.strip():
        return default
    try:
        val = int(text.strip())
    except ValueError:
        val = 0
    if val < 1:
        raise error(f"{env} must be a number of bytes >= 1, got {text!r}")
    return val


def read_bounded_bytes(path: str | Path, *, limit: int, what: str = "file", error: type[PssimError] = PssimError,
                       limit_env: str | None = None) -> bytes:
    """The bytes of a regular file of at most ``limit`` bytes, else ``error(one line)``.

    Refused before anything is read: a missing path, a folder, anything that is not a regular
    file (a FIFO, which would block, a device such as ``/dev/zero``, which never ends, a socket),
    a file over ``limit`` bytes. The file is opened without blocking and read up to ``limit + 1``
    bytes, so a file that grows (or lies about its size, as ``/proc`` files do) is refused too.
    ``limit_env`` names the variable that sets the limit, for the message.
    """
    import stat as _stat

    path = Path(path)
    how = f" ({limit_env} sets it)" if limit_env else ""

    def check(st) -> None:
        if _stat.S_ISDIR(st.st_mode):
            raise error(f"{what} {path} is a folder, not a file")
        if not _stat.S_ISREG(st.st_mode):
            kind = ("a FIFO" if _stat.S_ISFIFO(st.st_mode) else "a device" if _stat.S_ISCHR(st.st_mode)
                    or _stat.S_ISBLK(st.st_mode) else "a socket" if _stat.S_ISSOCK(st.st_mode) else "not a file")
            raise error(f"{what} {path} is {kind}, not a regular file")
        if st.st_size > limit:
            raise error(f"{what} {path} is {st.st_size} bytes, over the limit of {limit} bytes{how}")

    try:
        check(os.stat(path))
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
    except FileNotFoundError:
        raise error(f"{what} {path} does not exist") from None
    except NotADirectoryError:
        raise error(f"{what} {path} does not exist (a part of the path is a file)") from None
    except OSError as exc:
        raise error(f"cannot read {what} {path}: {exc.strerror or exc}") from None
    try:
        check(os.fstat(fd))  # the file opened is the one checked (not swapped for a FIFO since)
        chunks, size = [], 0
        while size <= limit:
            chunk = os.read(fd, min(1 << 20, limit + 1 - size))
            if not chunk:
                break
            chunks.append(chunk)
            size += len(chunk)
    except OSError as exc:
        raise error(f"cannot read {what} {path}: {exc.strerror or exc}") from None
    finally:
        os.close(fd)
    if size > limit:
        raise error(f"{what} {path} is over the limit of {limit} bytes{how}")
    return b"".join(chunks)


def read_bounded_text(path: str | Path, *, limit: int, what: str = "file", error: type[PssimError] = PssimError,
                      limit_env: str | None = None) -> str:
    """:func:`read_bounded_bytes` decoded as UTF-8 (a byte-order mark is dropped); not UTF-8:
    ``error(one line)`` naming the first bad byte."""
    data = read_bounded_bytes(path, limit=limit, what=what, error=error, limit_env=limit_env)
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise error(f"{what} {path} is not UTF-8 text (byte {exc.start})") from None


def _json_depth(obj: Any) -> int:
    """Nesting depth of parsed JSON (a scalar 0, ``[]`` 1), without recursion."""
    deepest, stack = 0, [(obj, 1)]
    while stack:
        o, d = stack.pop()
        if isinstance(o, (list, dict)):
            deepest = max(deepest, d)
            stack.extend((v, d + 1) for v in (o.values() if isinstance(o, dict) else o))
    return deepest


def parse_json_text(text: str, *, source: str, error: type[PssimError] = PssimError,
                    max_depth: int = MAX_JSON_DEPTH) -> Any:
    """``json.loads`` for untrusted text, every problem one line ``error(f"{source}: ...")``.

    Refused: text that is not JSON; ``NaN``, ``Infinity`` and numbers beyond the float range
    (``1e999``), which are not finite; integer literals of more than
    :data:`MAX_JSON_INT_DIGITS` digits; nesting deeper than ``max_depth``.
    """
    class _Refused(Exception):
        pass

    def constant(name: str):
        raise _Refused(f"{name} is not finite: JSON has no NaN or Infinity")

    def number(s: str) -> float:
        val = float(s)
        if not math.isfinite(val):
            raise _Refused(f"the number {s[:40]} is beyond the range of a float")
        return val

    def integer(s: str) -> int:
        if len(s.lstrip("-")) > MAX_JSON_INT_DIGITS:
            raise _Refused(f"an integer of {len(s.lstrip('-'))} digits (at most {MAX_JSON_INT_DIGITS})")
        return int(s)

    try:
        data = json.loads(text, parse_constant=constant, parse_float=number, parse_int=integer)
    except _Refused as exc:
        raise error(f"{source}: {exc}") from None
    except RecursionError:
        raise error(f"{source}: JSON nested too deeply (at most {max_depth} levels)") from None
    except json.JSONDecodeError as exc:
        raise error(f"{source}: not valid JSON ({exc.msg} at line {exc.lineno})") from None
    except ValueError as exc:
        raise error(f"{source}: not valid JSON ({exc})") from None
    if _json_depth(data) > max_depth:
        raise error(f"{source}: JSON nested too deeply (at most {max_depth} levels)")
    return data


def load_json_file(path: str | Path, *, limit: int = MAX_INPUT_BYTES, what: str = "file",
                   error: type[PssimError] = PssimError, max_depth: int = MAX_JSON_DEPTH,
                   limit_env: str | None = None) -> Any:
    """:func:`read_bounded_text` then :func:`parse_json_text` (messages name the path)."""
    text = read_bounded_text(path, limit=limit, what=what, error=error, limit_env=limit_env)
    return parse_json_text(text, source=str(path), error=error, max_depth=max_depth)
