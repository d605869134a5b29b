"""Validation vocabulary: outcomes, the error class and how numbers appear in verdict lines."""

from __future__ import annotations

import math

import numpy as np

from pssim.errors import PssimError

PASS, FAIL, INCONCLUSIVE = "PASS", "FAIL", "INCONCLUSIVE"
WORLDS = ("kinematic", "pybullet")
#: the report's format and version (``validation.json``)
FORMAT = "pssim-validation"
VERSION = 2
#: what validate writes into its folder (``force`` removes these and nothing else)
FILES = ("validation.json", "validation.md", "validation.png", "timeseries.csv", "report.html")
#: the per-step series each run records (the timeseries file and figure)
SERIES = ("polarization", "elongation", "centroid_distance")


class ValidationError(PssimError, ValueError):
    """Bad validation arguments (one-line message)."""


# -- numbers in lines: rounded, never None ------------------------------------------------------
def fmt_num(x, digits: int = 3) -> str:
    """A number for a verdict line: 3 significant digits, 'n/a' for a missing one."""
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "n/a"
    if isinstance(x, (bool, np.bool_)):
        return str(bool(x))
    if isinstance(x, (int, np.integer)):
        return str(int(x))
    x = float(x)
    if x == 0:
        return "0"
    s = f"{x:.{digits}g}"
    return s if "e" not in s else f"{x:.{digits}e}"


def fmt_pct(x) -> str:
    """A share as a whole percentage for a verdict line, 'n/a' for a missing one."""
    return "n/a" if x is None else f"{100 * float(x):.0f}%"


