"""The ``pssim`` command line: the one top layer that may reach every package.

Each group of subcommands lives in its own module with a ``register(subparsers)`` function
that adds parsers whose ``func`` takes the parsed arguments and returns an exit status.
User errors (:class:`pssim.errors.PssimError`) print one line and exit with status 2.
"""

from __future__ import annotations

import argparse
import importlib
import logging
import os
import shlex
import sys

from .. import __version__
from ..errors import PssimError
from .common import announce_compilation

# modules that contribute subcommands; a missing optional dependency hides only its own
_COMMAND_MODULES = ("pssim.cli.train", "pssim.cli.core", "pssim.cli.experiments", "pssim.cli.robots", "pssim.cli.validate", "pssim.cli.render",
                    "pssim.cli.export", "pssim.cli.reproduce", "pssim.cli.stress",
                    "pssim.cli.preflight")


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # one line, status 2, no usage dump
        self.exit(2, f"pssim: error: {message}\n")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="pssim", description="Interpretable swarm navigation with Projective Simulation.")
    parser.add_argument("--version", action="version", version=f"pssim {__version__}")
    parser.add_argument("-v", "--verbose", action="store_true", help="log progress details")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    for name in _COMMAND_MODULES:
        try:
            mod = importlib.import_module(name)
        except ModuleNotFoundError as exc:
            if exc.name and exc.name.startswith(name):
                continue  # that command group is not part of this build
            raise
        mod.register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    argv = list(sys.argv[1:] if argv is None else argv)
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO if args.verbose else logging.WARNING,
                        format="%(levelname)s %(name)s: %(message)s")
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    command = " ".join(filter(None, (args.command, getattr(args, "robots_command", None))))
    notice = announce_compilation(command, sys.stderr)  # "robots calibrate", "train", ...: only if not cached yet
    try:
        code = int(args.func(args) or 0)
        sys.stdout.flush()  # a closed pipe shows here, inside the handler below, not at the interpreter's exit
        return code
    except PssimError as exc:
        if notice is not None:
            notice.cancel()
        print(f"pssim: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"pssim: interrupted{_resume_hint(args, argv)}", file=sys.stderr)
        return 130
    except BrokenPipeError:  # the reader (head, less) closed stdout: stop quietly, as Unix tools do
        try:
            fd = os.open(os.devnull, os.O_WRONLY)
            os.dup2(fd, sys.stdout.fileno())  # so that the interpreter's final flush does not raise again
        except (OSError, ValueError):
            pass
        return 141
    finally:
        if notice is not None:
            notice.cancel()


def _resume_hint(args, argv: list[str] | tuple = ()) -> str:
    """``; resume with: pssim train --resume --out DIR`` for an interrupted training, the same
    command with ``--resume`` (and without ``--force``) for an interrupted stress suite, else nothing."""
    if args.command == "stress" and getattr(args, "out", None):
        cmd = ["pssim"] + [a for a in argv if a not in ("--force", "--resume")] + ["--resume"]
        return "; resume with: " + " ".join(shlex.quote(c) for c in cmd)
    if args.command != "train" or not getattr(args, "out", None):
        return ""
    cmd = ["pssim", "train", "--resume", "--out", args.out]
    if getattr(args, "workers", 1) != 1:
        cmd += ["--workers", str(args.workers)]
    if getattr(args, "scheduler", None):
        cmd += ["--scheduler", args.scheduler]
    return "; resume with: " + " ".join(shlex.quote(c) for c in cmd)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
