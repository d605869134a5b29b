"""The stress suite's run files: each finished run's figures in ``runs/c<config>_s<seed>.json``,
checked when a suite resumes (:func:`load_run`, :func:`check_run_figures`)."""

from __future__ import annotations

import json
import math
from pathlib import Path

from pssim.fileio import MAX_INPUT_BYTES, load_json_file

from .suite import StressError

#: the folder (in --out) holding each finished run's figures
RUNS_DIR = "runs"
RUN_FORMAT = "pssim-stress-run"


def finite_or_none(fig: dict) -> dict:
    """A run's figures with every non-finite number as None (not measured, as the statistics
    read NaN anyway), so the run file is strict JSON and a resumed run reads like a fresh one."""
    def clean(v):
        if isinstance(v, float) and not math.isfinite(v):
            return None
        if isinstance(v, list):
            return [x for x in (clean(x) for x in v) if x is not None]
        return v
    return {k: clean(v) for k, v in fig.items()}


def resume_dir(out_dir: str | Path) -> Path:
    from pssim.fileio import is_pssim_output

    out = Path(out_dir)
    if not out.is_dir():
        raise StressError(f"--resume: {out} is not a folder; start the suite without --resume")
    if not is_pssim_output(out) or not (out / RUNS_DIR).is_dir():
        raise StressError(f"--resume: {out} holds no stress runs to resume (no {RUNS_DIR}/ written by pssim stress)")
    return out


def load_run(path: Path, key: str, seed: int | None = None, config: int | None = None) -> dict | None:
    """A finished run's figures, None when it has no file; StressError when the file is another
    run's (other settings), unreadable, or holds a figure that is not a number in its range
    (:func:`check_run_figures`): a resumed report is built from these figures as they are."""
    if not path.exists() and not path.is_symlink():
        return None
    redo = "delete it to run that run again"
    try:
        data = load_json_file(path, limit=MAX_INPUT_BYTES, what="stress run file", error=StressError)
    except StressError as exc:
        why = str(exc).replace(f"{path}: ", "", 1).replace(f" {path}", "")
        raise StressError(f"--resume: {path} is not a stress run file ({why}); {redo}") from None
    if not (isinstance(data, dict) and data.get("format") == RUN_FORMAT and isinstance(data.get("figures"), dict)):
        raise StressError(f"--resume: {path} is not a stress run file; {redo}")
    if data.get("key") != key:
        raise StressError(f"--resume: {path.parent.parent} holds runs made with other settings (policy, robot, suite, "
                          "seeds, robots or steps differ); give the same arguments or a new --out")
    for name, want in (("seed", seed), ("config", config)):
        if want is not None and (data.get(name) != want or isinstance(data.get(name), bool)
                                 or (name == "seed" and data["figures"].get("seed") != want)):
            raise StressError(f"--resume: {path} says {name} {data.get(name)!r}, its name says {want}; {redo}")
    bad = check_run_figures(data["figures"])
    if bad:
        raise StressError(f"--resume: {path}: {bad}; {redo}")
    return data["figures"]


#: the range of each per-run figure (:func:`evaluation.stress.curves.run_figures`): (low, high,
#: integer); None is allowed for each (not measured), except where listed in _REQUIRED
_FIGURE_RANGES = {
    "healthy_arrived_fraction": (0, 1, False), "healthy_success": (0, 1, False), "success": (0, 1, False),
    "arrived_fraction": (0, 1, False), "first_arrival_time_s": (0, math.inf, False),
    "healthy_mean_arrival_s": (0, math.inf, False), "polarization_aligned": (0, 1, False),
    "polarization_steady_mean": (0, 1, False), "elongation_steady": (0, math.inf, False),
    "elongation_peak": (0, math.inf, False), "nav_contacts_per_robot_minute": (0, math.inf, False),
    "nav_impact_speed_p95_m_s": (0, math.inf, False), "nav_min_distance_diameters": (0, math.inf, False),
    "min_centre_distance_min_m": (0, math.inf, False), "nav_stuck_time_share": (0, 1, False),
    "stuck_robots": (0, math.inf, True), "tipped_robots": (0, math.inf, True), "wall_s": (0, math.inf, False),
    "healthy_robots": (0, math.inf, True), "seed": (0, math.inf, True),
}
_REQUIRED = ("seed", "first_arrival_time_s", "success")


def check_run_figures(fig: dict) -> str | None:
    """What is wrong with one run's figures (one phrase), or None: every figure the report
    reads is there and None or a finite number in its range (booleans are not numbers), the
    impact speeds a list of such numbers."""
    def bad_number(v, lo, hi, integer) -> str | None:
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            return "not a number"
        if not math.isfinite(v):
            return "not finite"
        if not lo <= v <= hi:
            return f"outside [{lo:g}, {hi:g}]"
        if integer and v != int(v):
            return "not a whole number"
        return None

    for name, (lo, hi, integer) in _FIGURE_RANGES.items():
        if name not in fig:
            if name in _REQUIRED:
                return f"figure {name!r} is missing"
            continue
        v = fig[name]
        if v is None:
            if name in _REQUIRED:
                return f"figure {name!r} is null"
            continue
        why = bad_number(v, lo, hi, integer)
        if why:
            return f"figure {name!r} = {json.dumps(v, default=str)[:40]} is {why}"
    speeds = fig.get("nav_impact_speeds_m_s", [])
    if speeds is not None:
        if not isinstance(speeds, list):
            return "figure 'nav_impact_speeds_m_s' is not a list"
        for v in speeds:
            why = bad_number(v, 0, math.inf, False)
            if why:
                return f"figure 'nav_impact_speeds_m_s' holds {json.dumps(v, default=str)[:40]}, {why}"
    if "first_arrival_censored" in fig and not isinstance(fig["first_arrival_censored"], bool):
        return "figure 'first_arrival_censored' is not true or false"
    return None


__all__ = ["RUNS_DIR", "RUN_FORMAT", "finite_or_none", "resume_dir", "load_run", "check_run_figures"]
