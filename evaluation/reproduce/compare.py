"""Two protocols' per-run figures compared: does a changed setting (float32, a kernel, a reading)
give the same distribution over runs as the reference protocol?

For every numeric column the two ``per_run.csv`` files share (``run`` and ``rollouts`` excepted):
the median of each, the two-sided Mann-Whitney U p-value (normal approximation with the tie
correction and the continuity correction) and the two-sided two-sample Kolmogorov-Smirnov p-value
(exact at the protocols' sizes: a count of lattice paths). Both are written
here in numpy (scipy is not a dependency of pssim); tests/test_compare_protocols.py pins them to
scipy's values on fixed samples.

With many figures some fall under 0.05 by chance: :func:`compare_per_run` reports the raw
p-values and the Holm-adjusted ones (family-wise over the figures compared), and a figure is
"differs" only when its Holm-adjusted Mann-Whitney p is under ``alpha``.
"""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np

from pssim.errors import PssimError


class CompareError(PssimError, ValueError):
    """A protocol folder or per_run.csv that cannot be compared (one line at the command line)."""


SKIP = ("run", "rollouts")


def _norm_sf(z: float) -> float:
    return 0.5 * math.erfc(z / math.sqrt(2.0))


def mann_whitney_p(a, b) -> float:
    """Two-sided Mann-Whitney U p-value: the normal approximation of U with the tie correction and
    a continuity correction of 0.5 (scipy.stats.mannwhitneyu(method="asymptotic")). 1.0 when every
    value is the same."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    n1, n2 = len(a), len(b)
    if n1 == 0 or n2 == 0:
        raise ValueError("mann_whitney_p: both samples need at least one value")
    x = np.concatenate([a, b])
    order = np.argsort(x, kind="mergesort")
    ranks = np.empty(len(x))
    xs = x[order]
    i = 0
    tie_term = 0.0
    while i < len(xs):  # average ranks over runs of equal values
        j = i
        while j + 1 < len(xs) and xs[j + 1] == xs[i]:
            j += 1
        ranks[order[i:j + 1]] = 0.5 * (i + j) + 1.0
        t = j - i + 1
        tie_term += t ** 3 - t
        i = j + 1
    u1 = ranks[:n1].sum() - n1 * (n1 + 1) / 2.0
    mu = n1 * n2 / 2.0
    n = n1 + n2
    var = n1 * n2 / 12.0 * ((n + 1) - tie_term / (n * (n - 1))) if n > 1 else 0.0
    if var <= 0:
        return 1.0
    u = max(u1, n1 * n2 - u1)
    z = (u - mu - 0.5) / math.sqrt(var)
    return float(min(1.0, 2.0 * _norm_sf(z)))


def _kolmogorov_sf(x: float) -> float:
    """P(K > x) for the Kolmogorov distribution: 2 sum_k (-1)^(k-1) exp(-2 k^2 x^2)."""
    if x < 0.2:  # x <= 0, or where the series converges slowly: the value is 1 to double precision
        return 1.0
    s = 0.0
    for k in range(1, 101):
        term = math.exp(-2.0 * k * k * x * x)
        s += term if k % 2 else -term
        if term < 1e-17:
            break
    return float(min(1.0, max(0.0, 2.0 * s)))


def ks_statistic(a, b) -> float:
    """sup_x |F_a(x) - F_b(x)| of the two empirical distribution functions."""
    a, b = np.sort(np.asarray(a, float)), np.sort(np.asarray(b, float))
    x = np.concatenate([a, b])
    fa = np.searchsorted(a, x, side="right") / len(a)
    fb = np.searchsorted(b, x, side="right") / len(b)
    return float(np.max(np.abs(fa - fb)))


def ks_p(a, b) -> float:
    """Two-sided two-sample Kolmogorov-Smirnov p-value P(D >= d): exact for n1 n2 <= 40,000 (the
    count of lattice paths from (0, 0) to (n1, n2) that keep |i / n1 - j / n2| below d, in
    integers), else the asymptotic Kolmogorov distribution with Stephens' correction."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    n1, n2 = len(a), len(b)
    if n1 == 0 or n2 == 0:
        raise ValueError("ks_p: both samples need at least one value")
    d = ks_statistic(a, b)
    if n1 * n2 > 40_000:
        en = math.sqrt(n1 * n2 / (n1 + n2))
        return _kolmogorov_sf((en + 0.12 + 0.11 / en) * d)
    dn = round(d * n1 * n2)  # D n1 n2 is an integer: |i n2 - j n1| at the sup
    row = [1] + [0] * n2  # paths to (i, j) that stayed inside |i n2 - j n1| < dn
    for j in range(1, n2 + 1):
        row[j] = row[j - 1] if abs(j * n1) < dn else 0
    for i in range(1, n1 + 1):
        row[0] = row[0] if abs(i * n2) < dn else 0
        for j in range(1, n2 + 1):
            row[j] = (row[j] + row[j - 1]) if abs(i * n2 - j * n1) < dn else 0
    inside = row[n2]
    return float(1.0 - inside / math.comb(n1 + n2, n1))


def holm(p: list[float]) -> list[float]:
    """Holm's step-down adjusted p-values (family-wise error over the list), in the list's order."""
    n = len(p)
    order = sorted(range(n), key=lambda i: p[i])
    out = [0.0] * n
    running = 0.0
    for rank, i in enumerate(order):
        running = max(running, min(1.0, (n - rank) * p[i]))
        out[i] = running
    return out


def read_per_run(path: Path) -> dict[str, np.ndarray]:
    """A protocol's per_run.csv as {column: its finite values}; the numeric columns only."""
    path = Path(path)
    if path.is_dir():
        path = path / "per_run.csv"
    if not path.is_file():
        raise CompareError(f"no per_run.csv at {path} (a protocol's folder or its per_run.csv)")
    try:
        with path.open(newline="") as fh:
            rows = list(csv.DictReader(fh))
    except (OSError, UnicodeDecodeError, csv.Error) as exc:
        raise CompareError(f"cannot read {path}: {exc}") from None
    if not rows:
        raise CompareError(f"{path} has no runs")
    cols: dict[str, np.ndarray] = {}
    for name in rows[0]:
        if name in SKIP:
            continue
        try:
            vals = np.array([float(r[name]) if (r[name] or "").strip() else np.nan for r in rows])
        except (TypeError, ValueError):
            continue  # a column of names, not numbers
        vals = vals[np.isfinite(vals)]  # a run without the figure (no arrival: NaN) is left out of it
        if len(vals):
            cols[name] = vals
    return cols


def compare_per_run(reference, other, alpha: float = 0.05) -> list[dict]:
    """One row per figure both protocols report: medians, Mann-Whitney and KS p-values, the
    Holm-adjusted Mann-Whitney p over the figures, and ``differs`` (adjusted p < alpha)."""
    a, b = read_per_run(reference), read_per_run(other)
    names = [n for n in a if n in b]
    if not names:
        raise CompareError("the two protocols share no numeric figure")
    mw = [mann_whitney_p(a[n], b[n]) for n in names]
    adj = holm(mw)
    return [{"figure": n, "runs": (len(a[n]), len(b[n])), "median_reference": float(np.median(a[n])),
             "median_other": float(np.median(b[n])), "mann_whitney_p": mw[i], "ks_p": ks_p(a[n], b[n]),
             "holm_p": adj[i], "differs": adj[i] < alpha} for i, n in enumerate(names)]


def markdown(rows: list[dict], labels=("reference", "other")) -> str:
    """The comparison as a markdown table."""
    out = [f"| figure | runs | {labels[0]} median | {labels[1]} median | Mann-Whitney p | KS p | Holm p | differs |",
           "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        out.append(f"| {r['figure']} | {r['runs'][0]}, {r['runs'][1]} | {r['median_reference']:.4g} | "
                   f"{r['median_other']:.4g} | {r['mann_whitney_p']:.3f} | {r['ks_p']:.3f} | {r['holm_p']:.3f} | "
                   f"{'yes' if r['differs'] else 'no'} |")
    return "\n".join(out)
