"""Lazy imports of the optional extras, and a guard that silences C-level output.

OpenCV and PyBullet are imported only when a renderer is built, so ``import evaluation.render``
works without them; a missing extra raises a :class:`pssim.errors.PssimError` naming the
extra to install.
"""

from __future__ import annotations

import contextlib
import os
import sys

from pssim.errors import PssimError


class MissingExtraError(PssimError, ImportError):
    """An optional dependency (OpenCV, PyBullet) is not installed."""


def require_cv2():
    """Return the ``cv2`` module or raise a one-line error naming the extra."""
    try:
        import cv2  # noqa: PLC0415
    except ImportError:
        raise MissingExtraError("video needs OpenCV: install pssim[video] "
                                "(pip install opencv-python-headless)") from None
    return cv2


def require_pybullet():
    """Return the ``pybullet`` module or raise a one-line error naming the extra."""
    try:
        import pybullet  # noqa: PLC0415
    except ImportError:
        raise MissingExtraError("PyBullet rendering needs pybullet: install pssim[physics]") from None
    return pybullet


@contextlib.contextmanager
def quiet_fds(*fds: int):
    """Send the given OS-level file descriptors to /dev/null for the duration.

    The EGL plugin prints its GL vendor strings on stdout and FFmpeg prints encoder failures on
    stderr from C code, which ``contextlib.redirect_stdout`` cannot catch; they would spoil
    ``--json`` output and one-line errors.
    """
    saved = []
    try:
        for stream in (sys.stdout, sys.stderr):
            try:
                stream.flush()
            except (AttributeError, ValueError, OSError):
                pass
        devnull = os.open(os.devnull, os.O_WRONLY)
        try:
            for fd in fds:
                try:
                    saved.append((fd, os.dup(fd)))
                    os.dup2(devnull, fd)
                except OSError:  # fd not open (embedded interpreters): nothing to silence
                    continue
        finally:
            os.close(devnull)
        yield
    finally:
        for fd, copy in reversed(saved):
            os.dup2(copy, fd)
            os.close(copy)
