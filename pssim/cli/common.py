"""Argument converters and output helpers shared by the subcommand modules."""

from __future__ import annotations

import argparse
import json
from typing import Any

from ..fileio import json_default


def positive_int(name: str):
    """argparse type: an integer >= 1, with a one-line error naming the option."""
    def conv(text: str) -> int:
        try:
            val = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name} must be an integer, got {text!r}") from None
        if val < 1:
            raise argparse.ArgumentTypeError(f"{name} must be >= 1, got {val}")
        return val
    return conv


def nonneg_float(name: str):
    """argparse type: a finite number >= 0."""
    def conv(text: str) -> float:
        try:
            val = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name} must be a number, got {text!r}") from None
        if not val >= 0 or val == float("inf"):
            raise argparse.ArgumentTypeError(f"{name} must be a finite number >= 0, got {text}")
        return val
    return conv


def emit_json(obj: Any) -> None:
    """Print one JSON object on stdout (the ``--json`` summary)."""
    print(json.dumps(obj, default=json_default))
