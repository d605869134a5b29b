"""A training run's folder files (:mod:`pssim.training`): the checkpoint, log.csv and
probabilities.csv, read back bounded and checked when a training resumes, and cut to the
checkpoint (a half-written last line goes)."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from .config import Config
from .errors import PssimError
from .fileio import MAX_INPUT_BYTES, atomic_write_text, byte_limit, parse_json_text, read_bounded_text

LOG_FIELDS = ["episode", "mean_reward", "entropy", "certainty", "final_polarization",
              "final_mean_distance", "seconds"]

#: per-episode probability log of each run: ``episode`` and the 9 x m p(a|s) of H after that episode
PROB_FILE = "probabilities.csv"

#: the largest log.csv / probabilities.csv a resume reads back (bytes; 5000 episodes of m = 15
#: write about 6 MB of probabilities); the environment variable sets another
MAX_LOG_BYTES = 256 * 1024 * 1024
MAX_LOG_BYTES_ENV = "PSSIM_MAX_LOG_BYTES"

class TrainingDirError(PssimError):
    """The output folder exists, is not a training folder, or does not match the config."""


def read_checkpoint(rdir: Path, m: int) -> tuple[int, np.ndarray | None]:
    path = rdir / "checkpoint.json"
    if not path.exists():
        return 0, None
    what = f"{path}: unreadable checkpoint"
    data = parse_json_text(read_bounded_text(path, limit=MAX_INPUT_BYTES, what="checkpoint", error=TrainingDirError),
                           source=what, error=TrainingDirError)
    if not isinstance(data, dict) or "H" not in data or "episodes_done" not in data:
        raise TrainingDirError(f"{what} (expected an object with episodes_done and H)")
    done, rows = data["episodes_done"], data["H"]
    if not isinstance(done, int) or isinstance(done, bool) or done < 0:
        raise TrainingDirError(f"{path}: episodes_done must be a whole number >= 0, got {_short(done)}")
    if not (isinstance(rows, list) and len(rows) == 9
            and all(isinstance(r, list) and len(r) == m
                    and all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in r) for r in rows)):
        raise TrainingDirError(f"{path}: checkpoint H must be 9 rows of m = {m} numbers")
    H = np.array(rows, dtype=np.float64)
    if not np.all(np.isfinite(H)) or not np.all(H > 0):
        raise TrainingDirError(f"{path}: checkpoint H has the wrong shape or invalid values (not all finite and > 0)")
    return done, H


def _short(val: Any) -> str:
    text = json.dumps(val)
    return text if len(text) <= 40 else text[:40] + "..."


def _csv_lines(path: Path, header: list[str]) -> list[str]:
    """The lines of a log the training wrote, its header checked: one line on anything else."""
    text = read_bounded_text(path, limit=byte_limit(MAX_LOG_BYTES_ENV, MAX_LOG_BYTES, TrainingDirError), what="log",
                             error=TrainingDirError, limit_env=MAX_LOG_BYTES_ENV)
    lines = text.splitlines(keepends=True)
    if not lines or lines[0].rstrip("\r\n") != ",".join(header):
        raise TrainingDirError(f"{path}: not the log this training writes (its header differs); restore it, "
                               "or start a new --out")
    return lines


def _episode(line: str) -> int | None:
    """The episode number a complete log line starts with, else None."""
    head = line.split(",", 1)[0]
    return int(head) if head.isdigit() and len(head) < 19 and line.endswith("\n") else None


def _bad_row(lines: list[str], width: int, finite: bool) -> int | None:
    """The index of the first line that is not ``width`` numbers (finite ones if ``finite``), else None."""
    for i, line in enumerate(lines):
        cells = line.rstrip("\r\n").split(",")
        try:
            vals = [float(c) for c in cells[1:]]
        except ValueError:
            return i
        if len(cells) != width or (finite and not all(math.isfinite(v) for v in vals)):
            return i
    return None


def truncate_log(path: Path, rows: int, *, write: bool = True) -> None:
    """Keep the header and the first ``rows`` episode rows (rows after the last checkpoint go).
    A log with fewer complete rows than the checkpoint's episodes lost rows: refused; so are
    rows out of order. ``write=False``: only the checks."""
    if not path.exists():
        if rows:
            raise TrainingDirError(f"{path} is missing but the checkpoint holds {rows} episodes: restore it, "
                                   "or start a new --out")
        return
    lines = _csv_lines(path, LOG_FIELDS)
    complete = [ln for ln in lines[1:] if ln.endswith("\n")]
    if len(complete) < rows:
        raise TrainingDirError(f"{path} holds {len(complete)} episodes but the checkpoint {rows}: the log lost "
                               "rows; restore it, or start a new --out")
    if [_episode(ln) for ln in complete[:rows]] != list(range(1, rows + 1)):
        raise TrainingDirError(f"{path}: its first {rows} rows are not episodes 1 to {rows} in order; restore it, "
                               "or start a new --out")
    if (bad := _bad_row(complete[:rows], len(LOG_FIELDS), finite=False)) is not None:
        raise TrainingDirError(f"{path}: row {bad + 1} is not {len(LOG_FIELDS)} numbers; restore it, or start a new --out")
    if write:
        atomic_write_text(path, "".join(lines[:1] + complete[:rows]))


def probability_fields(m: int) -> list[str]:
    """The columns of ``probabilities.csv``: ``episode``, then ``p_s{s}_a{a}`` state by state."""
    return ["episode"] + [f"p_s{s}_a{a}" for s in range(9) for a in range(m)]


def probability_row(episode: int, H: np.ndarray) -> list[str]:
    """One ``probabilities.csv`` row: the ECM table p(a|s) = h[s,a] / sum_b h[s,b] to 6 significant digits
    (a 5000-episode run of m = 15 writes about 6 MB; the exact H is in the checkpoint and policy files)."""
    P = H / H.sum(axis=1, keepdims=True)
    return [str(episode)] + [f"{p:.6g}" for p in P.ravel()]


def truncate_episodes(path: Path, done: int, m: int, *, write: bool = True) -> None:
    """Keep the header and the rows of episodes 1..``done`` (the rows after the last checkpoint,
    and a line a killed process left half written, go), as :func:`truncate_log` does for log.csv;
    a header that is not this training's, or kept rows that are not consecutive up to ``done``, are refused."""
    if not path.exists():
        return
    lines = _csv_lines(path, probability_fields(m))
    keep = [ln for ln in lines[1:] if (e := _episode(ln)) is not None and e <= done]
    episodes = [_episode(ln) for ln in keep]  # from 1, or from a resume of a folder older than the file
    if episodes and episodes != list(range(episodes[0], done + 1)):
        raise TrainingDirError(f"{path}: its rows up to the checkpoint are not consecutive episodes ending at {done}; "
                               "restore it, or start a new --out")
    if (bad := _bad_row(keep, 1 + 9 * m, finite=True)) is not None:
        raise TrainingDirError(f"{path}: the row of episode {episodes[bad]} is not {9 * m} finite probabilities; "
                               "restore it, or start a new --out")
    if write:
        atomic_write_text(path, "".join(lines[:1] + keep))


def check_resumable(rdir: Path, cfg: Config) -> None:
    """Refuse, before anything is written, a run folder a resume of ``cfg`` could not continue:
    its checkpoint, its logs against the checkpoint (the checks of :func:`train_run`, reading only)."""
    done, H = read_checkpoint(rdir, cfg.agent.m)
    if done > cfg.training.episodes:  # the policy's provenance must not claim fewer episodes than H holds
        raise TrainingDirError(f"{rdir / 'checkpoint.json'} holds {done} episodes, more than the "
                               f"{cfg.training.episodes} asked for; resume with --episodes {done} or more")
    if H is not None and done:
        truncate_log(rdir / "log.csv", done, write=False)
        truncate_episodes(rdir / PROB_FILE, done, cfg.agent.m, write=False)


__all__ = ["LOG_FIELDS", "PROB_FILE", "MAX_LOG_BYTES", "MAX_LOG_BYTES_ENV", "TrainingDirError", "read_checkpoint",
           "truncate_log", "truncate_episodes", "probability_fields", "probability_row", "check_resumable"]
