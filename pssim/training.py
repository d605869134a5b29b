"""Training of many independent runs, with logs, snapshots, atomic checkpoints and resume.

Layout of a training folder::

    DIR/manifest.json            config, command, pssim version, runs (written first)
    DIR/config.toml              the resolved config, readable
    DIR/run_000/log.csv          one row per episode
    DIR/run_000/checkpoint.json  H after the last checkpointed episode (atomic)
    DIR/run_000/snapshots/policy_ep000500.json
    DIR/run_000/policy.json      H after the last episode
    DIR/summary.json             per-run final metrics, written at the end

Episode e of run r draws all its randomness from SeedSequence([seed, r, e]); glow restarts at
every episode and H is checkpointed exactly (JSON floats round-trip), so a resumed run gives
the bit-identical H of an uninterrupted one.
"""

from __future__ import annotations

import csv
import json
import logging
import multiprocessing as mp
import queue as queue_mod
import shutil
import time
from pathlib import Path
from typing import Any, Callable

import numpy as np

from . import __version__
from .config import Config, ConfigError, dumps_toml
from .errors import PssimError
from .metrics import average_certainty, average_entropy
from .policy import Policy, atomic_write_text, utc_now

log = logging.getLogger(__name__)

LOG_FIELDS = ["episode", "mean_reward", "entropy", "certainty", "final_polarization",
              "final_mean_distance", "seconds"]


class TrainingDirError(PssimError):
    """The output folder exists, is not a training folder, or does not match the config."""


def episode_function(backend: str) -> Callable[[np.ndarray, Config, int, int], dict[str, float]]:
    """Return f(H, cfg, run, episode) -> stats that trains one episode in place on H."""
    if backend == "kernel":
        from .kernels import train_episode  # numba

        def run_kernel(H, cfg, run, episode):
            ss = np.random.SeedSequence([cfg.training.seed, run, episode])
            return dict(train_episode(H, cfg.agent, cfg.scenario, ss))
        return run_kernel
    if backend == "interface":
        from .kinematic import KinematicWorld
        from .learning import GlowLearner, episode_seeds, interface_train_episode

        cache: dict[str, Any] = {}

        def run_interface(H, cfg, run, episode):
            if "world" not in cache:
                cache["world"] = KinematicWorld(cfg.scenario)
                cache["learner"] = GlowLearner(cfg.agent, cfg.scenario.N)
            pol = Policy.from_agent_config(cfg.agent, H)
            pol.H = H  # share memory: learn in place
            st = interface_train_episode(cache["world"], pol, cfg.agent, episode_seeds(cfg.training.seed, run, episode),
                                         learner=cache["learner"])
            return st.as_dict()
        return run_interface
    raise ConfigError(f"unknown training backend {backend!r}; use 'kernel' or 'interface'")


def _run_dir(out: Path, run: int) -> Path:
    return out / f"run_{run:03d}"


def _provenance(cfg: Config, run: int, episodes: int, command: str | None, backend: str) -> dict[str, Any]:
    return {"command": command, "config": cfg.to_dict(), "seed": cfg.training.seed, "run": run,
            "episodes": episodes, "backend": backend, "pssim_version": __version__, "created": utc_now()}


def _read_checkpoint(rdir: Path, m: int) -> tuple[int, np.ndarray | None]:
    path = rdir / "checkpoint.json"
    if not path.exists():
        return 0, None
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
        H = np.array(data["H"], dtype=np.float64)
        done = int(data["episodes_done"])
    except (ValueError, KeyError, TypeError) as exc:
        raise TrainingDirError(f"{path}: unreadable checkpoint ({exc})") from None
    if H.shape != (9, m) or not np.all(np.isfinite(H)) or not np.all(H > 0):
        raise TrainingDirError(f"{path}: checkpoint H has the wrong shape or invalid values")
    return done, H


def _truncate_log(path: Path, rows: int) -> None:
    """Keep the header and the first ``rows`` episode rows (rows after the last checkpoint go)."""
    if not path.exists():
        return
    with open(path, newline="", encoding="utf-8") as fh:
        lines = fh.readlines()
    keep = lines[: rows + 1]
    atomic_write_text(path, "".join(keep))


def train_run(out: str | Path, cfg_dict: dict, run: int, backend: str = "kernel", command: str | None = None,
              progress_queue=None) -> dict[str, Any]:
    """Train (or resume) one run in ``out/run_XXX``; returns its final summary."""
    cfg = Config.from_dict(cfg_dict)
    out = Path(out)
    rdir = _run_dir(out, run)
    (rdir / "snapshots").mkdir(parents=True, exist_ok=True)
    episodes = cfg.training.episodes
    done, H = _read_checkpoint(rdir, cfg.agent.m)
    if H is None:
        H = np.ones((9, cfg.agent.m))
        done = 0
    log_path = rdir / "log.csv"
    if done == 0 or not log_path.exists():
        atomic_write_text(log_path, ",".join(LOG_FIELDS) + "\n")
    else:
        _truncate_log(log_path, done)
    if progress_queue is not None and done:
        progress_queue.put(done)
    fn = episode_function(backend)
    snapshots = set(s for s in cfg.training.snapshots if s <= episodes)
    every = cfg.training.checkpoint_every
    with open(log_path, "a", newline="", encoding="utf-8") as fh:
        writer = csv.writer(fh)
        for ep in range(done, episodes):
            t0 = time.perf_counter()
            stats = fn(H, cfg, run, ep)
            secs = time.perf_counter() - t0
            writer.writerow([ep + 1, repr(float(stats["mean_reward"])), repr(average_entropy(H)),
                             repr(average_certainty(H)), repr(float(stats["final_polarization"])),
                             repr(float(stats.get("final_mean_distance", float("nan")))), f"{secs:.4f}"])
            fh.flush()
            n_done = ep + 1
            if n_done in snapshots:
                Policy.from_agent_config(cfg.agent, H.copy(), _provenance(cfg, run, n_done, command, backend)).save(
                    rdir / "snapshots" / f"policy_ep{n_done:06d}.json")
            if n_done % every == 0 or n_done == episodes:
                atomic_write_text(rdir / "checkpoint.json",
                                  json.dumps({"episodes_done": n_done, "H": H.tolist()}) + "\n")
            if progress_queue is not None:
                progress_queue.put(1)
    pol = Policy.from_agent_config(cfg.agent, H.copy(), _provenance(cfg, run, episodes, command, backend))
    pol.save(rdir / "policy.json")
    return {"run": run, "episodes": episodes, "entropy": average_entropy(H), "certainty": average_certainty(H),
            "deterministic_rows": int((pol.probabilities().max(axis=1) >= 0.95).sum()),
            "policy": str((rdir / "policy.json").relative_to(out))}


def prepare_out_dir(out: Path, cfg: Config, *, resume: bool, force: bool, command: str | None) -> Config:
    """Check or create the training folder; returns the config to train with.

    A fresh folder gets a manifest. ``resume`` continues the folder's own config (only the
    number of episodes and runs may grow). An existing folder is never touched without
    ``resume`` or ``force``; ``force`` removes only a previous training's files.
    """
    manifest = out / "manifest.json"
    if resume:
        if not manifest.exists():
            raise TrainingDirError(f"{out}: nothing to resume (no manifest.json)")
        try:
            old = Config.from_dict(json.loads(manifest.read_text(encoding="utf-8"))["config"], source=str(manifest))
        except (ValueError, KeyError) as exc:
            raise TrainingDirError(f"{manifest}: unreadable ({exc})") from None
        if old.agent != cfg.agent or old.scenario != cfg.scenario or old.training.seed != cfg.training.seed:
            raise TrainingDirError(f"{out} was trained with a different agent/scenario/seed; "
                                   "resume with the same options (see its config.toml)")
        cfg = Config(agent=old.agent, scenario=old.scenario, training=cfg.training)
    elif out.exists() and any(out.iterdir()):
        if not force:
            raise TrainingDirError(f"output folder {out} exists and is not empty; use --resume to continue it "
                                   "or --force to replace it")
        if not manifest.exists():
            raise TrainingDirError(f"output folder {out} is not a pssim training folder; refusing to delete it "
                                   "even with --force")
        for child in out.iterdir():
            if child.is_dir() and child.name.startswith("run_"):
                shutil.rmtree(child)
            elif child.name in ("manifest.json", "config.toml", "summary.json"):
                child.unlink()
    out.mkdir(parents=True, exist_ok=True)
    atomic_write_text(manifest, json.dumps({"format": "pssim-training", "pssim_version": __version__,
                                            "command": command, "created": utc_now(),
                                            "config": cfg.to_dict()}, indent=1) + "\n")
    atomic_write_text(out / "config.toml", dumps_toml(cfg))
    return cfg


def _train_run_job(args: tuple) -> dict[str, Any]:
    """:func:`train_run` on one tuple of arguments (for executors that map one-argument functions)."""
    return train_run(*args)


def train(cfg: Config, out: str | Path, *, workers: int = 1, resume: bool = False, force: bool = False,
          backend: str = "kernel", command: str | None = None, progress: bool = True,
          executor: Callable | None = None) -> dict[str, Any]:
    """Train ``cfg.training.runs`` independent runs in parallel processes; returns the summary.

    ``executor(fn, jobs, on_done=...)``, when given, runs the runs instead of local processes
    (the CLI passes a dask.distributed map for ``--scheduler``; the folder must then be on a
    file system every worker sees). Progress then advances by whole runs.
    """
    out = Path(out)
    cfg = prepare_out_dir(out, cfg, resume=resume, force=force, command=command)
    runs = cfg.training.runs
    total = runs * cfg.training.episodes
    workers = max(1, min(int(workers), runs))
    t0 = time.perf_counter()
    results: list[dict[str, Any]] = []
    bar = _progress_bar(total, progress)
    try:
        if executor is not None:
            jobs = [(str(out), cfg.to_dict(), r, backend, command, None) for r in range(runs)]
            results = list(executor(_train_run_job, jobs, on_done=lambda: bar.update(cfg.training.episodes)))
        elif workers == 1:
            class _Q:
                def put(self, n):
                    bar.update(n)
            for r in range(runs):
                results.append(train_run(out, cfg.to_dict(), r, backend, command, _Q()))
        else:
            ctx = mp.get_context("spawn")
            with ctx.Manager() as manager:
                q = manager.Queue()
                with ctx.Pool(workers) as pool:
                    pending = [pool.apply_async(train_run, (str(out), cfg.to_dict(), r, backend, command, q))
                               for r in range(runs)]
                    while pending:
                        _drain(q, bar, timeout=0.2)
                        still = []
                        for p in pending:
                            if p.ready():
                                results.append(p.get())
                            else:
                                still.append(p)
                        pending = still
                    _drain(q, bar, timeout=0)
    finally:
        bar.close()
    results.sort(key=lambda d: d["run"])
    summary = {"out": str(out), "runs": runs, "episodes": cfg.training.episodes,
               "steps_per_episode": cfg.scenario.steps, "N": cfg.scenario.N, "backend": backend,
               "wall_seconds": time.perf_counter() - t0, "workers": workers, "per_run": results,
               "entropy_mean": float(np.mean([r["entropy"] for r in results])),
               "certainty_mean": float(np.mean([r["certainty"] for r in results]))}
    atomic_write_text(out / "summary.json", json.dumps(summary, indent=1) + "\n")
    return summary


def _drain(q, bar, timeout: float) -> None:
    try:
        n = q.get(timeout=timeout) if timeout else q.get_nowait()
        bar.update(n)
        while True:
            bar.update(q.get_nowait())
    except (queue_mod.Empty, EOFError, OSError):
        pass


def _progress_bar(total: int, enabled: bool):
    from tqdm import tqdm

    return tqdm(total=total, unit="ep", desc="training", disable=not enabled, dynamic_ncols=True)
