"""Export a policy for other tools: a C header for microcontrollers, the policy JSON, a CSV table.

API::

    from pssim.export import export_policy, integer_thresholds, integer_action
    paths = export_policy(policy, "c", out_dir)      # [out_dir / "pssim_policy.h"]
    T = integer_thresholds(policy.H)                 # (9, m) uint32, the header's table
    a = integer_action(T, state, u32)                # what the header's pssim_action returns

**The integer draw** (the specification the C header implements). With the float64 running row
sums ``c[s, a] = h[s, 0] + ... + h[s, a]`` (``numpy.cumsum`` left to right, the same sums as
:func:`pssim.model.sample_actions`) and ``C[s] = c[s, m-1]``::

    T[s, a] = min(floor(2**32 * c[s, a] / C[s]), 2**32 - 1)   for a < m - 1  (exact rational floor)
    T[s, m-1] = 2**32 - 1 (UINT32_MAX), standing for 2**32: it is never compared

and for a uniform 32-bit ``u32`` the action is the smallest ``a < m-1`` with ``u32 < T[s, a]``,
else ``m - 1``. Under a uniform ``u32`` action ``a`` therefore has probability
``(T[s, a] - T[s, a-1]) / 2**32`` (``T[s, -1] = 0``, ``T[s, m-1] = 2**32``), within ``2**-32`` of
``h[s, a] / C[s]``.

**Relation to the float draw.** :func:`pssim.model.sample_actions` with a float ``u`` in
``[0, 1)`` picks the smallest ``a`` with ``c[s, a] > u * C[s]``. With ``u32 = floor(u * 2**32)``
the integer draw picks the same action, except when ``u`` lies within one integer step *below*
a threshold: ``floor(u * 2**32) == T[s, a]`` while ``u < c[s, a] / C[s]``, where the float
draw takes ``a`` and the integer draw a later action. The integer action is never the earlier
one (up to the float64 rounding of ``u * C[s]`` in the reference). For ``u`` uniform the chance
of a disagreement is below ``(m - 1) * 2**-32`` per draw: none in 10,000 random draws
(``tests/test_export.py`` counts them and also plants ``u`` inside those steps).

**The percept in C** (``pssim_state``) bins the two angles in float32 against the float32
nearest to ``radians(theta_th_deg)``; pssim bins float64 angles against the float64 threshold
(:func:`pssim.model.percept.bin_angle`). For angles given as float32 the two agree except for
an angle exactly equal to the float32 threshold when that rounds above the float64 one.

Library code: numpy and the standard library only, no printing; errors are
:class:`ExportError` (one line, exit status 2 on the command line).
"""

from __future__ import annotations

import hashlib
import json
import math
from fractions import Fraction
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from . import __version__
from .errors import PssimError
from .fileio import atomic_write_text, prepare_output_dir, write_csv
from .model import action_turns_deg
from .policy import Policy, state_name

#: format -> the one file it writes
FILENAMES = {"c": "pssim_policy.h", "json": "policy.json", "csv": "policy.csv"}
FORMATS = tuple(FILENAMES)
UINT32_MAX = 2**32 - 1


class ExportError(PssimError):
    """A bad export request (unknown format, unusable output folder): one line."""


# -- the integer scheme ----------------------------------------------------------------------
def integer_thresholds(H: np.ndarray) -> np.ndarray:
    """(9, m) uint32 cumulative thresholds of H (the rule in the module docstring)."""
    H = np.asarray(H, dtype=np.float64)
    cum = np.cumsum(H, axis=1)
    scale = Fraction(2**32)
    out = np.full(H.shape, UINT32_MAX, dtype=np.uint32)
    for s in range(H.shape[0]):
        total = Fraction(float(cum[s, -1]))
        for a in range(H.shape[1] - 1):
            t = (Fraction(float(cum[s, a])) * scale) // total
            out[s, a] = min(int(t), UINT32_MAX)
    return out


def integer_action(table: np.ndarray, state, u32):
    """The Python twin of the header's ``pssim_action``: the smallest a < m-1 with u32 < table[state, a], else m-1.

    ``state`` and ``u32`` are integers or equal-length arrays; returns an int or an int64 array.
    """
    table = np.asarray(table, dtype=np.uint64)
    s = np.asarray(state, dtype=np.int64)
    u = np.asarray(u32, dtype=np.uint64)
    scalar = s.ndim == 0 and u.ndim == 0
    s, u = np.atleast_1d(s), np.atleast_1d(u)
    m = table.shape[1]
    below = u[:, None] < table[s, : m - 1]          # (n, m-1)
    a = np.where(below.any(axis=1), below.argmax(axis=1), m - 1).astype(np.int64)
    return int(a[0]) if scalar else a


# -- file contents ---------------------------------------------------------------------------
def policy_json_text(policy: Policy) -> str:
    """The policy file exactly as :meth:`pssim.policy.Policy.save` writes it."""
    return json.dumps(policy.to_dict(), indent=1) + "\n"


def _c_float(x: float) -> str:
    """A C float literal for the float32 nearest x (shortest digits that round-trip in float32)."""
    text = np.format_float_positional(np.float32(x), unique=True, trim="0")
    return f"{text}f"


def _comment_text(val: Any, limit: int = 160) -> str:
    """A provenance value made safe for a C block comment: printable ASCII, no comment end."""
    text = "".join(ch if 32 <= ord(ch) < 127 else "?" for ch in str(val))
    text = text.replace("*/", "* /")
    return text if len(text) <= limit else text[: limit - 3] + "..."


#: the header's comment from THE STEP on (after the policy's provenance): the C API and its rules
_STEP_TEXT = """\
 *
 * THE STEP (pssim docs/model.md, sections 2-4):
 *   int s = pssim_state(theta_n, theta_t);   angles in radians, see PERCEPT
 *   int a = pssim_action(s, u);              u: a uniform 32-bit random number
 *   turn the heading by pssim_turn_mrad[a] milliradians (positive = left), then drive on.
 * A robot without a 32-bit generator can join four uniform bytes into u.
 *
 * PERCEPT. theta_n is the signed angle from the robot's heading to the sum of the headings
 * of its PSSIM_K = {k} nearest neighbours, theta_t the one to the target: radians in
 * (-pi, pi], counter-clockwise positive (a positive angle is on the left). Add any sensor
 * noise first and wrap the result into (-pi, pi]. Each angle gets a bin: PSSIM_RIGHT (0) if
 * theta < -PSSIM_THETA_TH_RAD, PSSIM_ALIGNED (1) if |theta| <= PSSIM_THETA_TH_RAD (the
 * boundary is aligned; so is NaN), PSSIM_LEFT (2) if theta > PSSIM_THETA_TH_RAD.
 * The state is 3 * (neighbour bin) + (target bin):
{states}
 * PSSIM_THETA_TH_RAD is the float32 nearest radians(PSSIM_THETA_TH_DEG); pssim itself bins in
 * float64, so an angle exactly on that float32 value may bin differently there.
 *
 * ACTION. Action a (0 .. PSSIM_M-1) turns the heading by (a - (PSSIM_M-1)/2) * PSSIM_DTHETA_DEG
 * degrees: pssim_turn_deg[a] ({deg_note}) or pssim_turn_mrad[a]
 * (milliradians, rounded to the nearest). PSSIM_STRAIGHT is the action that goes straight.
 *
 * SAMPLING (integers only). pssim_threshold[s][a] = min(floor(2^32 * c[s][a] / c[s][M-1]),
 * UINT32_MAX) for a < M-1, where c[s][a] = h[s][0] + ... + h[s][a] are the float64 running
 * sums of the policy's H row, left to right, and the floor is exact. The last column is
 * UINT32_MAX and stands for 2^32: pssim_action never compares it and returns M-1 when no
 * earlier threshold exceeds u. pssim_action(s, u) is the smallest a with u < threshold[s][a],
 * so a uniform u draws a with probability (T[s][a] - T[s][a-1]) / 2^32 (T[s][-1] = 0),
 * within 2^-32 of p(a|s) = h[s][a] / sum_b h[s][b]. Against pssim's float draw
 * (pssim.model.sample_actions with u in [0, 1)) and u = floor(u_float * 2^32): the same action,
 * except when u_float lies less than one integer step below a threshold; then this picks a
 * later action. The Python twin is pssim.export.integer_action.
 *
 * C99; no dynamic memory; pssim_action uses no floating point. Define PSSIM_NO_FLOAT to leave
 * out pssim_state, the only float code. The tables are static const, one copy in each file
 * that includes this header. To keep the table in AVR flash (Kilobot), define before the
 * #include: PSSIM_TABLE_ATTR as PROGMEM and PSSIM_READ_THRESHOLD(s, a) as
 * pgm_read_dword(&pssim_threshold[s][a]).
 */
#ifndef PSSIM_POLICY_H
#define PSSIM_POLICY_H

#include <stdint.h>
"""

#: the bin names and the table attribute hooks (after the numeric #defines)
_MACROS = """\
#define PSSIM_RIGHT 0
#define PSSIM_ALIGNED 1
#define PSSIM_LEFT 2

#ifndef PSSIM_TABLE_ATTR
#define PSSIM_TABLE_ATTR
#endif
#ifndef PSSIM_READ_THRESHOLD
#define PSSIM_READ_THRESHOLD(s, a) (pssim_threshold[(s)][(a)])
#endif
"""

#: the header's functions (after the tables): the percept state and the integer action draw
_FUNCTIONS = """\
#ifndef PSSIM_NO_FLOAT
static inline int pssim_bin(float theta)
{
    if (theta > PSSIM_THETA_TH_RAD) return PSSIM_LEFT;
    if (theta < -PSSIM_THETA_TH_RAD) return PSSIM_RIGHT;
    return PSSIM_ALIGNED;
}

/* percept state 0..8 from the neighbour and target angles (radians in (-pi, pi], + = left) */
static inline int pssim_state(float theta_n, float theta_t)
{
    return 3 * pssim_bin(theta_n) + pssim_bin(theta_t);
}
#endif

/* action 0..PSSIM_M-1 for a state and a uniform 32-bit random number; -1 for a bad state */
static inline int pssim_action(int state, uint32_t u)
{
    int a;
    if (state < 0 || state >= PSSIM_STATES) return -1;
    for (a = 0; a < PSSIM_M - 1; ++a)
        if (u < PSSIM_READ_THRESHOLD(state, a)) return a;
    return PSSIM_M - 1;
}

#endif /* PSSIM_POLICY_H */
"""


def c_header(policy: Policy, *, source: str | None = None, thresholds: np.ndarray | None = None) -> str:
    """The text of ``pssim_policy.h`` (C99). ``thresholds`` replaces the table (tests plant errors with it)."""
    m = policy.m
    T = integer_thresholds(policy.H) if thresholds is None else np.asarray(thresholds)
    if T.shape != (9, m):
        raise ExportError(f"thresholds must have shape (9, {m}), got {T.shape}")
    turns_deg = action_turns_deg(m, policy.dtheta_deg)
    deg_int = [int(round(float(t))) for t in turns_deg]
    deg_exact = all(abs(d - float(t)) < 1e-9 for d, t in zip(deg_int, turns_deg))
    deg_note = ("exact" if deg_exact else
                f"rounded to whole degrees; the exact turn is (a - {(m - 1) // 2}) * PSSIM_DTHETA_DEG")
    head = ["/* pssim_policy.h: a Projective Simulation swarm-navigation policy, for a microcontroller.", " *",
            f" * Generated by pssim {__version__} (`pssim export POLICY --format c --out DIR`); do not edit,",
            " * export again. The same policy always gives the same file. The policy:"]
    states = "\n".join(f" *     {s}  {state_name(s)}" for s in range(9))
    text = "\n".join(head + _provenance_lines(policy, source)) + "\n"
    text += _STEP_TEXT.format(k=policy.k, states=states, deg_note=deg_note) + "\n"
    text += "\n".join(_define_lines(policy)) + "\n" + _MACROS + "\n"
    mrad = [int(round(math.radians(float(t)) * 1000.0)) for t in turns_deg]
    text += "\n".join(_table_lines(policy, T, deg_int, mrad)) + "\n\n"
    return text + _FUNCTIONS


def _provenance_lines(policy: Policy, source: str | None) -> list[str]:
    """The comment lines naming the policy: its source, the policy file's sha256, its provenance."""
    sha = hashlib.sha256(policy_json_text(policy).encode("utf-8")).hexdigest()
    lines = [f" *   source: {_comment_text(source)}"] if source else []
    lines.append(f" *   sha256 of the policy file (pssim export --format json): {sha}")
    for key, val in policy.provenance.items():
        if isinstance(val, (str, int, float, bool)) and key != "source":
            lines.append(f" *   {_comment_text(key, 40)}: {_comment_text(val)}")
    sel = policy.provenance.get("selection")
    if isinstance(sel, dict) and isinstance(sel.get("command"), str):
        lines.append(f" *   selected by: {_comment_text(sel['command'])}")
    return lines


def _define_lines(policy: Policy) -> list[str]:
    """The numeric #defines, their comments aligned: sizes, the straight action, the angles."""
    m = policy.m
    th_rad = math.radians(policy.theta_th_deg)
    mant, _, expo = float.hex(float(np.float32(th_rad))).partition("p")
    th_hex = f"{mant.rstrip('0').rstrip('.')}p{expo}"
    defines = [
        ("PSSIM_STATES", "9", "percept states"),
        ("PSSIM_M", str(m), "actions"),
        ("PSSIM_K", str(policy.k), "neighbours in the percept"),
        ("PSSIM_STRAIGHT", str((m - 1) // 2), "the action that goes straight"),
        ("PSSIM_DTHETA_DEG", _c_float(policy.dtheta_deg), "turn between neighbouring actions, degrees"),
        ("PSSIM_THETA_TH_DEG", _c_float(policy.theta_th_deg), "percept threshold, degrees"),
        ("PSSIM_THETA_TH_RAD", _c_float(th_rad), f"the same in radians: float32 {th_hex}"),
    ]
    width = max(len(f"#define {n} {v}") for n, v, _ in defines) + 2
    return [f"#define {n} {v}".ljust(width) + f"/* {note} */" for n, v, note in defines]


def _table_lines(policy: Policy, T: np.ndarray, deg_int: list[int], mrad: list[int]) -> list[str]:
    """The turn tables and the threshold table, each state's row under its p(a|s) comment."""
    prob = policy.probabilities()
    lines = ["/* turn of each action: degrees, milliradians; positive = left (counter-clockwise) */",
             f"static const int32_t pssim_turn_deg[PSSIM_M] = {{{', '.join(str(d) for d in deg_int)}}};",
             f"static const int32_t pssim_turn_mrad[PSSIM_M] = {{{', '.join(str(r) for r in mrad)}}};", "",
             "/* cumulative thresholds, one row per state (p(a|s) of each row in the comment above it) */",
             "static const uint32_t pssim_threshold[PSSIM_STATES][PSSIM_M] PSSIM_TABLE_ATTR = {"]
    for s in range(9):
        lines.append(f"    /* {s}: {state_name(s)}; p = {' '.join(f'{p:.3f}' for p in prob[s])} */")
        vals = [f"{int(t)}u" for t in T[s]]
        chunks = [", ".join(vals[i:i + 6]) for i in range(0, policy.m, 6)]
        lines.append("    {" + ",\n     ".join(chunks) + "},")
    lines.append("};")
    return lines


def csv_fields(policy: Policy) -> list[str]:
    """Header of the CSV table: state, name, then one column per action named by its turn."""
    turns = action_turns_deg(policy.m, policy.dtheta_deg)
    return ["state", "name"] + [f"{float(t):+g} deg" if t else "0 deg" for t in turns]


def csv_rows(policy: Policy) -> list[list[Any]]:
    """One row per state: index, name, p(a|s) for every action (full float precision)."""
    prob = policy.probabilities()
    return [[s, state_name(s), *(float(p) for p in prob[s])] for s in range(9)]


# -- writing ---------------------------------------------------------------------------------
def export_policy(policy: Policy, fmt: str | Sequence[str], out_dir: str | Path, *, force: bool = False,
                  source: str | None = None) -> list[Path]:
    """Write ``policy`` in format ``fmt`` ('c', 'json', 'csv', or a list of them) into ``out_dir``.

    Returns the files written, in the order of ``fmt``. The folder goes through
    :func:`pssim.fileio.prepare_output_dir` once (an existing folder of yours is never
    overwritten; ``force`` only replaces files a previous export wrote there). ``source``
    names where the policy came from, for the C header's comment.
    """
    fmts = [fmt] if isinstance(fmt, str) else list(fmt)
    bad = [f for f in fmts if f not in FILENAMES]
    if bad or not fmts:
        raise ExportError(f"unknown export format {bad[0] if bad else ''!r}; choose from {', '.join(FORMATS)}")
    fmts = list(dict.fromkeys(fmts))
    names = [FILENAMES[f] for f in fmts]
    out = prepare_output_dir(out_dir, force=force, error=ExportError, command="export", owned=names)
    written = []
    for f, name in zip(fmts, names):
        path = out / name
        try:
            if f == "c":
                atomic_write_text(path, c_header(policy, source=source))
            elif f == "json":
                atomic_write_text(path, policy_json_text(policy))
            else:
                write_csv(path, csv_rows(policy), fields=csv_fields(policy))
        except OSError as exc:
            raise ExportError(f"cannot write {path}: {exc.strerror}") from None
        written.append(path)
    return written
