"""Training of many independent runs, with logs, snapshots, atomic checkpoints and resume.

Layout of a training folder::

    DIR/manifest.json            config, command, pssim version, runs (written first)
    DIR/config.toml              the resolved config, readable
    DIR/run_000/log.csv          one row per episode
    DIR/run_000/probabilities.csv  one row per episode: p(a|s) of H after it (p_s{s}_a{a}, 6 digits)
    DIR/run_000/checkpoint.json  H after the last checkpointed episode (atomic)
    DIR/run_000/snapshots/policy_ep000500.json
    DIR/run_000/policy.json      H after the last episode
    DIR/summary.json             per-run final metrics, written at the end
    DIR/.pssim-output.json       pssim's output-folder marker (:mod:`pssim.fileio`)

Episode e of run r draws all its randomness from SeedSequence([seed, r, e]); glow restarts at
every episode and H is checkpointed exactly (JSON floats round-trip), so a resumed run gives
the bit-identical H of an uninterrupted one. A resumed training continues the folder's own
config (:func:`resume_config`); only the numbers of episodes and runs may grow.

Runs are jobs of :func:`pssim.runner.run_jobs` (local processes or a dask cluster); the
progress bar counts episodes, reported from inside each run.
"""

from __future__ import annotations

import dataclasses
import json
import logging
import time
from pathlib import Path
from typing import Any, Callable

import numpy as np

from . import __version__
from .config import Config, ConfigError, dumps_toml, read_toml_file
from .fileio import LOCK_NAME, atomic_write_text, is_pssim_output, load_json_file, prepare_output_dir, write_csv
from .folderlock import FolderLock
from .run_files import (LOG_FIELDS, PROB_FILE, TrainingDirError, check_resumable, probability_fields,
                        probability_row, read_checkpoint, truncate_episodes, truncate_log)
from .model.metrics import average_certainty, average_entropy
from .policy import Policy, utc_now
from .runner import run_jobs

log = logging.getLogger(__name__)

#: what a training writes into its folder (``--force`` removes these and nothing else)
OWNED = ("run_*", "manifest.json", "config.toml", "summary.json", "training.png", "probabilities.png")

#: training options that may grow on resume (more episodes, more runs); every other must match
GROWABLE = ("episodes", "runs")


def world_factory(spec: dict[str, Any]) -> Callable[..., Any]:
    """The World factory a plain-data spec names: ``{"factory": "package.module:function",
    "kwargs": {...}}``, called as ``factory(scenario, **kwargs)``. This is how a training runs in
    a world the core does not know (``robots.world:training_world``, PyBullet) without importing it."""
    import importlib

    name = str(spec.get("factory", ""))
    mod, _, fn = name.partition(":")
    if not mod or not fn:
        raise ConfigError(f"world factory {name!r} must read 'package.module:function'")
    try:
        return getattr(importlib.import_module(mod), fn)
    except (ImportError, AttributeError) as exc:
        raise ConfigError(f"world factory {name!r} cannot be loaded ({exc})") from None


def kernel_refusal(cfg: Config, raise_: bool = False) -> str | None:
    """Why the fused training kernel cannot train ``cfg`` (it has every perception model, but
    only an empty plane and ideal actuation), or None. ``raise_``: as a ConfigError."""
    from .config import ActuationConfig, ArenaConfig, FaultConfig

    parts = [name for name, val, nominal in (("[arena]", cfg.arena, ArenaConfig()),
                                             ("[actuation]", cfg.actuation, ActuationConfig()),
                                             ("[faults]", cfg.faults, FaultConfig())) if val != nominal]
    why = None if not parts else (f"the fused training kernel does not model {', '.join(parts)}; train with "
                                  "backend 'interface' (--backend interface), which steps the point world with them")
    if why is None and cfg.safety.enabled:
        why = ("the fused training kernel does not model the avoidance layer ([safety] enabled); train with it "
               "through the robot's twin: pssim train --robot ROBOT --safety on")
    if why and raise_:
        raise ConfigError(why)
    return why


def episode_function(backend: str, world: dict[str, Any] | None = None
                     ) -> Callable[[np.ndarray, Config, int, int], dict[str, float]]:
    """Return f(H, cfg, run, episode) -> stats that trains one episode in place on H.

    ``kernel``: the fast path (:func:`pssim.episode.train_episode`); ``interface``: the
    reference model (:func:`pssim.model.run_episode`) through the World interface of the
    point-agent world, or of the world that ``world`` names (:func:`world_factory`; one world
    per process, reset every episode). All draw episode e of run r from SeedSequence([seed, r, e]).
    """
    from .episode import episode_seeds

    if backend == "kernel":
        from .episode import train_episode

        cache_k: dict[str, Any] = {}

        def run_kernel(H, cfg, run, episode):
            if "checked" not in cache_k:
                kernel_refusal(cfg, raise_=True)
                cache_k["checked"] = True
            rec = train_episode(H, cfg.agent, cfg.scenario, episode_seeds(cfg.training.seed, run, episode),
                                perception=None if cfg.perception.exact else cfg.perception)
            return _episode_stats(rec)
        return run_kernel
    if world is not None and backend != "interface":
        raise ConfigError("a training in another world runs through the World interface (backend 'interface')")
    if backend == "interface":
        from .kinematic import KinematicWorld
        from .model import StreamRandom, run_episode

        cache: dict[str, Any] = {}

        def run_interface(H, cfg, run, episode):
            if "world" not in cache:
                if world is None:
                    from .perception import make_perception

                    if cfg.safety.enabled:
                        raise ConfigError("[safety] enabled needs the robot's sensor geometry: train with "
                                          "pssim train --robot ROBOT --safety on")

                    cache["world"] = KinematicWorld(cfg.scenario, perception=make_perception(cfg.perception, cfg.agent.k),
                                                    arena=cfg.arena, actuation=cfg.actuation, faults=cfg.faults)
                else:
                    cache["world"] = world_factory(world)(cfg.scenario, **world.get("kwargs", {}))
            world_ = cache["world"]
            random = StreamRandom(episode_seeds(cfg.training.seed, run, episode), cfg.scenario.N, cfg.agent.sigma_rad)
            return _episode_stats(run_episode(world_, H, cfg.agent, random))
        return run_interface
    raise ConfigError(f"unknown training backend {backend!r}; use 'kernel' or 'interface'")


def _episode_stats(rec) -> dict[str, float]:
    return {"mean_reward": rec.mean_reward, "final_polarization": rec.final_polarization,
            "final_mean_distance": rec.final_mean_distance}


def _run_dir(out: Path, run: int) -> Path:
    return out / f"run_{run:03d}"


def _provenance(cfg: Config, run: int, episodes: int, command: str | None, backend: str) -> dict[str, Any]:
    return {"command": command, "config": cfg.to_dict(), "seed": cfg.training.seed, "run": run,
            "episodes": episodes, "backend": backend, "pssim_version": __version__, "created": utc_now()}


def train_run(out: str | Path, cfg_dict: dict, run: int, backend: str = "kernel", command: str | None = None,
              progress: Callable[[int], None] | None = None, world: dict[str, Any] | None = None,
              init: dict[str, Any] | None = None) -> dict[str, Any]:
    """Train (or resume) one run in ``out/run_XXX``; returns its final summary.

    ``progress(n)`` is called with the episodes already done (on resume) and then with 1
    after every episode. ``world``: see :func:`episode_function`. ``init``: ``{"H": (9, m)
    list, "source": text}``, the H a fresh run starts from (default all ones; continued learning).
    """
    cfg = Config.from_dict(cfg_dict)
    out = Path(out)
    rdir = _run_dir(out, run)
    (rdir / "snapshots").mkdir(parents=True, exist_ok=True)
    episodes = cfg.training.episodes
    check_resumable(rdir, cfg)
    done, H = read_checkpoint(rdir, cfg.agent.m)
    if H is None:
        H = np.ones((9, cfg.agent.m)) if init is None else np.array(init["H"], dtype=np.float64)
        if H.shape != (9, cfg.agent.m):
            raise TrainingDirError(f"the initial H has shape {H.shape}, the config's m = {cfg.agent.m} needs (9, {cfg.agent.m})")
        done = 0
    log_path = rdir / "log.csv"
    if done == 0:
        write_csv(log_path, [], LOG_FIELDS)
    else:
        truncate_log(log_path, done)
    prob_path, prob_fields = rdir / PROB_FILE, probability_fields(cfg.agent.m)
    if done == 0 or not prob_path.exists():
        write_csv(prob_path, [], prob_fields)
    else:
        truncate_episodes(prob_path, done, cfg.agent.m)
    if progress is not None and done:
        progress(done)
    fn = episode_function(backend, world)

    def provenance(n: int) -> dict[str, Any]:
        prov = _provenance(cfg, run, n, command, backend)
        if world is not None:
            prov["world"] = world
        if init is not None:
            prov["init"] = init.get("source")
        return prov
    snapshots = set(s for s in cfg.training.snapshots if s <= episodes)
    every = cfg.training.checkpoint_every
    for ep in range(done, episodes):
        t0 = time.perf_counter()
        stats = fn(H, cfg, run, ep)
        secs = time.perf_counter() - t0
        write_csv(log_path, [[ep + 1, repr(float(stats["mean_reward"])), repr(average_entropy(H)),
                              repr(average_certainty(H)), repr(float(stats["final_polarization"])),
                              repr(float(stats.get("final_mean_distance", float("nan")))), f"{secs:.4f}"]],
                  LOG_FIELDS, append=True)
        write_csv(prob_path, [probability_row(ep + 1, H)], prob_fields, append=True)
        n_done = ep + 1
        if n_done in snapshots:
            Policy.from_agent_config(cfg.agent, H.copy(), provenance(n_done)).save(
                rdir / "snapshots" / f"policy_ep{n_done:06d}.json")
        if n_done % every == 0 or n_done == episodes:
            atomic_write_text(rdir / "checkpoint.json",
                              json.dumps({"episodes_done": n_done, "H": H.tolist()}) + "\n")
        if progress is not None:
            progress(1)
    pol = Policy.from_agent_config(cfg.agent, H.copy(), provenance(episodes))
    pol.save(rdir / "policy.json")
    return {"run": run, "episodes": episodes, "entropy": average_entropy(H), "certainty": average_certainty(H),
            "deterministic_rows": int((pol.probabilities().max(axis=1) >= 0.95).sum()),
            "policy": str((rdir / "policy.json").relative_to(out))}


def _flat_keys(d: dict, prefix: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, v in d.items():
        if isinstance(v, dict):
            out.update(_flat_keys(v, f"{prefix}{k}."))
        else:
            out[f"{prefix}{k}"] = v
    return out


def config_edits(out: str | Path) -> tuple[Config, list[str]]:
    """The folder's ``config.toml`` and the keys in which it differs from the manifest's
    config (empty: not edited). A missing config.toml counts as not edited."""
    out = Path(out)
    old = read_training_config(out)
    path = out / "config.toml"
    if not path.is_file():
        return old, []
    try:
        edited = Config.from_dict(read_toml_file(path), source=str(path))
    except ConfigError as exc:
        raise TrainingDirError(f"{path}: unreadable ({exc})") from None
    a, b = _flat_keys(old.to_dict()), _flat_keys(edited.to_dict())
    return edited, sorted(k for k in set(a) | set(b) if a.get(k) != b.get(k))


def read_training_config(out: str | Path) -> Config:
    """The config a training folder was trained with (its manifest.json)."""
    out = Path(out)
    manifest = out / "manifest.json"
    if not manifest.exists():
        raise TrainingDirError(f"{out}: nothing to resume (no manifest.json)")
    data = load_json_file(manifest, what="manifest", error=TrainingDirError)
    if not isinstance(data, dict) or not isinstance(data.get("config"), dict):
        raise TrainingDirError(f"{manifest}: unreadable (no config object)")
    try:
        return Config.from_dict(data["config"], source=str(manifest))
    except ConfigError as exc:
        raise TrainingDirError(f"{manifest}: unreadable ({exc})") from None


def _checked_edits(out: str | Path, accept_config: bool) -> tuple[Config, list[str]]:
    """:func:`config_edits`, refused when edited unless ``accept_config`` (an unedited
    config.toml equals the manifest's config, so the one returned is the one to continue)."""
    edited, keys = config_edits(out)
    if keys and not accept_config:
        shown = ", ".join(keys[:4]) + (f" and {len(keys) - 4} more" if len(keys) > 4 else "")
        raise TrainingDirError(f"{Path(out) / 'config.toml'} was edited since the training began ({shown}); "
                               "restore it, or resume with --accept-config to train on with the edit")
    return edited, keys


def resume_base(out: str | Path, accept_config: bool = False) -> Config:
    """The config a resume continues: the manifest's, unless ``config.toml`` was edited, which
    is refused naming the keys, or with ``accept_config`` taken as the new config."""
    return _checked_edits(out, accept_config)[0]


def _fmt(val: Any) -> str:
    if isinstance(val, (list, tuple)):
        return " ".join(_fmt(v) for v in val)
    return f"{val:g}" if isinstance(val, float) else str(val)


def resume_config(out: str | Path, overrides: list[tuple[str, str, str, Any]] = (),
                  accept_config: bool = False) -> Config:
    """The config to resume the training in ``out`` with: the folder's own (its manifest,
    also written as ``config.toml``), changed only where ``overrides`` may grow it.

    ``overrides``: ``(label, section, key, value)`` for every option the user gave, e.g.
    ``("--m 9", "agent", "m", 9)``. A value that differs from the folder's is an error naming
    the label (``--m 9 contradicts D/config.toml (m = 15)``), except ``training.episodes``
    and ``training.runs``, which may increase (never decrease: the checkpoints and logs hold
    more than a smaller number would say).
    """
    out = Path(out)
    old = resume_base(out, accept_config)
    data = old.to_dict()
    where = out / "config.toml"
    for label, sec, key, val in overrides:
        have = data.get(sec, {}).get(key)
        want = list(val) if isinstance(val, tuple) else val
        if sec == "training" and key in GROWABLE:
            if want < have:
                raise TrainingDirError(f"{label} is fewer than the {have} {key} in {where}; a resumed training "
                                       f"cannot shrink (start a new --out, or use --{key} {have} or more)")
            data[sec][key] = want
        elif want != have and not (isinstance(have, float) and isinstance(want, (int, float))
                                   and float(want) == have):
            raise TrainingDirError(f"{label} contradicts {where} ({key} = {_fmt(have)})")
    return Config.from_dict(data, source=str(where))


def prepare_out_dir(out: Path, cfg: Config, *, resume: bool, force: bool, command: str | None,
                    accept_config: bool = False, world: dict[str, Any] | None = None) -> Config:
    """Check or create the training folder; returns the config to train with.

    A fresh folder gets a manifest. ``resume`` continues the folder's own config: agent,
    scenario and training settings must match it, and only the numbers of episodes and runs
    may grow (:func:`resume_config` builds such a config from command-line options). An
    existing folder is never touched without ``resume`` or ``force``; ``force`` removes only a
    previous training's files (:func:`pssim.fileio.prepare_output_dir` on a folder with a
    training manifest).

    A fresh folder's manifest records ``world`` (the World a training in another world steps,
    e.g. the twin with the avoidance layer; :func:`folder_world` reads it back); a resume given
    another world than the folder's is refused.
    """
    manifest = out / "manifest.json"
    record: dict[str, Any] = {}
    if resume:
        old, keys = _checked_edits(out, accept_config)  # config.toml read once (the manifest checked)
        record = load_json_file(manifest, what="manifest", error=TrainingDirError)
        if keys:
            record.setdefault("accepted_config", []).append({"at": utc_now(), "keys": keys, "command": command})
        if old.agent != cfg.agent or old.scenario != cfg.scenario or old.training.seed != cfg.training.seed:
            raise TrainingDirError(f"{out} was trained with a different agent/scenario/seed; "
                                   "resume with the same options (see its config.toml)")
        for key in GROWABLE:
            if getattr(cfg.training, key) < getattr(old.training, key):
                raise TrainingDirError(f"{out} holds {getattr(old.training, key)} {key}; a resumed training "
                                       f"cannot shrink to {getattr(cfg.training, key)} (use a new folder)")
        kept = record.get("world")
        if world is not None and kept is not None and world != kept:
            raise TrainingDirError(f"{out} was trained in another world ({kept.get('factory')}); resume it as it "
                                   "was started")
        cfg = dataclasses.replace(old, training=cfg.training)  # every section of the folder's own config
        for run in range(cfg.training.runs):  # before the manifest and config.toml are rewritten
            check_resumable(_run_dir(out, run), cfg)
    elif out.exists() and not out.is_dir():
        raise TrainingDirError(f"output path {out} exists and is not a folder")
    elif out.exists() and any(p.name != LOCK_NAME for p in out.iterdir()):
        if not force:
            raise TrainingDirError(f"output folder {out} exists and is not empty; use --resume to continue it "
                                   "or --force to replace it")
        if not manifest.exists() and not is_pssim_output(out):
            raise TrainingDirError(f"output folder {out} is not a pssim training folder; refusing to delete it "
                                   "even with --force")
    if not resume:
        prepare_output_dir(out, force, TrainingDirError, command="train", owned=OWNED, known_pssim=manifest.exists())
    if resume and record.get("created"):  # the original command and date stay; each resume is added
        record.setdefault("resumed", []).append({"command": command, "at": utc_now(), "pssim_version": __version__})
        record["config"] = cfg.to_dict()
    else:
        record = {"format": "pssim-training", "pssim_version": __version__, "command": command, "created": utc_now(),
                  "config": cfg.to_dict()}
        if world is not None:
            record["world"] = world
    atomic_write_text(manifest, json.dumps(record, indent=1) + "\n")
    atomic_write_text(out / "config.toml", dumps_toml(cfg))
    return cfg


def folder_world(out: str | Path) -> dict[str, Any] | None:
    """The world spec a training folder's manifest records (None: the point-agent world, or no
    manifest yet)."""
    manifest = Path(out) / "manifest.json"
    if not manifest.exists():
        return None
    world = load_json_file(manifest, what="manifest", error=TrainingDirError).get("world")
    if world is not None and not (isinstance(world, dict) and isinstance(world.get("factory"), str)
                                  and isinstance(world.get("kwargs", {}), dict)):
        raise TrainingDirError(f"{manifest}: 'world' must be a table with a 'factory' text and 'kwargs'")
    return world


def _train_run_job(job: dict, progress) -> dict[str, Any]:
    """:func:`train_run` on one job of :func:`pssim.runner.run_jobs` (plain data)."""
    return train_run(job["out"], job["config"], job["run"], job["backend"], job["command"], progress,
                     job.get("world"), job.get("init"))


def train(cfg: Config, out: str | Path, *, workers: int = 1, resume: bool = False, force: bool = False,
          backend: str = "kernel", command: str | None = None, progress: bool = True,
          scheduler: str | None = None, world: dict[str, Any] | None = None,
          init: dict[str, Any] | None = None, accept_config: bool = False) -> dict[str, Any]:
    """Train ``cfg.training.runs`` independent runs, in parallel processes; returns the summary.

    ``scheduler`` (``"local"`` or ``"tcp://HOST:8786"``) runs the runs on a dask.distributed
    cluster (the folder must then be on a file system every worker sees); progress then
    advances when a run finishes. Results are the same either way.
    """
    out = Path(out)
    if resume and world is None:  # a training in another world resumes in it
        world = folder_world(out)
        backend = backend if world is None else "interface"
    if backend == "kernel":  # one line before the folder is made: the kernel would ignore these sections
        kernel_refusal(cfg, raise_=True)
    if world is not None:  # one line on a bad world spec, before the folder is made or a worker starts
        episode_function(backend, world)
        world_factory(world)
    if out.exists() and not out.is_dir():
        raise TrainingDirError(f"output path {out} exists and is not a folder")
    if resume and not (out / "manifest.json").exists():
        raise TrainingDirError(f"{out}: nothing to resume (no manifest.json)")
    with FolderLock(out, f"pssim {command or 'train'}"):  # one writer per folder (kill -9 frees it)
        return _train_locked(cfg, out, workers=workers, resume=resume, force=force, backend=backend, command=command,
                             progress=progress, scheduler=scheduler, world=world, init=init,
                             accept_config=accept_config)


def _train_locked(cfg: Config, out: Path, *, workers: int, resume: bool, force: bool, backend: str,
                  command: str | None, progress: bool, scheduler: str | None, world: dict[str, Any] | None,
                  init: dict[str, Any] | None, accept_config: bool) -> dict[str, Any]:
    cfg = prepare_out_dir(out, cfg, resume=resume, force=force, command=command, accept_config=accept_config,
                          world=world)
    runs = cfg.training.runs
    workers = max(1, min(int(workers), runs))
    t0 = time.perf_counter()
    jobs = [{"out": str(out), "config": cfg.to_dict(), "run": r, "backend": backend, "command": command,
             "world": world, "init": init} for r in range(runs)]
    results = run_jobs(_train_run_job, jobs, workers=workers, scheduler=scheduler, desc="training", unit="ep",
                       progress=progress, total=runs * cfg.training.episodes, report=True)
    summary = {"out": str(out), "runs": runs, "episodes": cfg.training.episodes,
               "steps_per_episode": cfg.scenario.steps, "N": cfg.scenario.N, "backend": backend,
               "wall_seconds": time.perf_counter() - t0, "workers": workers, "per_run": results,
               "entropy_mean": float(np.mean([r["entropy"] for r in results])),
               "certainty_mean": float(np.mean([r["certainty"] for r in results]))}
    if world is not None:
        summary["world"] = world
    if init is not None:
        summary["init"] = init.get("source")
    atomic_write_text(out / "summary.json", json.dumps(summary, indent=1) + "\n")
    return summary
