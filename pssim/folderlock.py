"""An exclusive lock per output folder, so two pssim processes never write into one folder.

``with FolderLock(out, "train"):`` holds ``out/.pssim-lock`` (created if needed) with an
advisory ``flock`` for as long as the block runs. The kernel releases the lock when its
process dies, however it dies (kill -9 included), so a lock can never outlive its holder. The
file also records who holds it (pid, host, command, since), and that record names the holder:

- held by a live process: :class:`FolderBusyError`, one line: ``DIR is in use by pid 4242
  (pssim train, since 2026-12-22T02:40:11Z); wait for it to finish or stop it``;
- left by a process that died (the file names a pid, but nobody holds the lock): taken over,
  with one warning on the log naming the dead pid.

Where ``flock`` is unavailable (a file system without it), the lock degrades to the pid record
alone: a live pid on this host still refuses.
"""

from __future__ import annotations

import json
import logging
import os
import socket
from pathlib import Path

from .errors import PssimError
from .fileio import LOCK_NAME

log = logging.getLogger(__name__)

try:  # POSIX
    import fcntl
except ImportError:  # pragma: no cover - not POSIX
    fcntl = None  # type: ignore[assignment]


class FolderBusyError(PssimError):
    """Another live pssim process holds the output folder."""


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _holder_text(info: dict) -> str:
    cmd = info.get("command") or "pssim"
    return f"pid {info.get('pid')} ({cmd}, since {info.get('since')})"


class FolderLock:
    """Hold ``folder/.pssim-lock`` exclusively while the ``with`` block runs (module docstring)."""

    def __init__(self, folder: str | Path, command: str | None = None):
        self.folder = Path(folder)
        self.path = self.folder / LOCK_NAME
        self.command = command
        self._fd: int | None = None
        self.stale: dict | None = None  # the record of a dead holder this lock took over

    def _read(self) -> dict:
        try:
            return json.loads(self.path.read_text(encoding="utf-8") or "{}")
        except (OSError, ValueError):
            return {}

    def acquire(self) -> "FolderLock":
        from .policy import utc_now

        self.folder.mkdir(parents=True, exist_ok=True)
        fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
        info = self._read()
        if fcntl is not None:
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError:
                os.close(fd)
                raise FolderBusyError(f"{self.folder} is in use by {_holder_text(info)}; wait for it to finish "
                                      "or stop it") from None
        elif info.get("pid") and info.get("host") == socket.gethostname() and _alive(int(info["pid"])) \
                and int(info["pid"]) != os.getpid():  # pragma: no cover - no flock
            os.close(fd)
            raise FolderBusyError(f"{self.folder} is in use by {_holder_text(info)}; wait for it or stop it")
        if info.get("pid") and int(info.get("pid", 0)) != os.getpid():
            self.stale = info
            log.warning("%s: took over the lock left by %s, which is no longer running", self.folder,
                        _holder_text(info))
        record = json.dumps({"pid": os.getpid(), "host": socket.gethostname(), "command": self.command,
                             "since": utc_now()})
        os.ftruncate(fd, 0)
        os.pwrite(fd, record.encode(), 0)
        self._fd = fd
        return self

    def release(self) -> None:
        if self._fd is None:
            return
        try:
            os.ftruncate(self._fd, 0)  # no holder named: the next one takes it silently
        except OSError:
            pass
        if fcntl is not None:
            fcntl.flock(self._fd, fcntl.LOCK_UN)
        os.close(self._fd)
        self._fd = None

    def __enter__(self) -> "FolderLock":
        return self.acquire()

    def __exit__(self, *exc) -> None:
        self.release()


__all__ = ["FolderLock", "FolderBusyError"]
