"""``pssim ARGV`` run in-process for the tests (a helper module, not collected)."""

from __future__ import annotations

import contextlib
import io
import warnings

from pssim.cli import main


def cli(*argv: str) -> tuple[int, str, str]:
    """``pssim ARGV`` in-process: (exit status, stdout, stderr); RuntimeWarnings fail the test."""
    out, err = io.StringIO(), io.StringIO()
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            try:
                rc = main(list(argv))
            except SystemExit as exc:  # argparse's one-line errors
                rc = exc.code
    return rc, out.getvalue(), err.getvalue()
