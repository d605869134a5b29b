"""``pssim demo``: the quick start in one command.

On the shipped default policy: 20 e-pucks in PyBullet and their point-agent twin (same
scenario, same seed), written into one output folder:

- ``pybullet.mp4``: the PyBullet run, follow camera, with the overlays;
- ``side_by_side.mp4``: the twin (left, the robots as rings over it) next to the PyBullet
  run (right), time-aligned by control step;
- ``validation/``: :func:`evaluation.validate.validate`'s report (JSON, Markdown, PNG, CSV,
  and ``report.html`` with the side-by-side video embedded) on a few seeds;
- ``demo.json``: what was run, where the files are, and the key figures.

The default size fits in well under 3 minutes on 2 cores (measured in the module's report):
600 control steps (60 s at 0.1 m/s: the group aligns within ~10 s and reaches the target at
about 43 s), 640x480 frames of every 2nd step at 25 fps, validation on 2 seeds in 2 processes.
"""

from __future__ import annotations

import json
import logging
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from pssim.fileio import prepare_output_dir
from pssim.errors import PssimError
from pssim.fileio import atomic_write_text
from pssim.policy import Policy, load_policy

from .render.runs import RenderOptions, render_pybullet

log = logging.getLogger(__name__)


class DemoError(PssimError, ValueError):
    """Bad demo options or output folder."""


@dataclass(frozen=True)
class DemoSettings:
    """Sizes of the demo. ``fast()`` is the reduced variant (tests, slow machines)."""

    n: int = 20
    steps: int = 600
    width: int = 640
    height: int = 480
    fps: float = 25.0
    every: int = 2
    seeds: int = 2
    workers: int = 2
    robot: str = "epuck"

    @classmethod
    def fast(cls, **kw) -> "DemoSettings":
        base = dict(width=320, height=240, every=4, seeds=1, workers=1)
        base.update(kw)
        return cls(**base)


#: what the demo writes into its folder (``force`` removes these and nothing else)
FILES = ("pybullet.mp4", "side_by_side.mp4", "validation", "demo.json")


def prepare_folder(out: Path, force: bool) -> None:
    """The output folder must be empty or new, or pssim's with ``force`` (:func:`pssim.fileio.prepare_output_dir`)."""
    prepare_output_dir(out, force, DemoError, command="demo", owned=FILES)


def run_demo(out: str | Path, *, policy: Policy | None = None, settings: DemoSettings = DemoSettings(),
             force: bool = False, progress: bool = True, seed: int = 0) -> dict[str, Any]:
    """Run the demo into folder ``out`` and return its summary (also written as demo.json)."""
    from robots.world import robot_scenario  # noqa: PLC0415
    from robots.spec import load_robot  # noqa: PLC0415

    from .validate import validate  # noqa: PLC0415

    t0 = time.perf_counter()
    out = Path(out)
    if settings.n < 2 or settings.steps < 1:
        raise DemoError(f"--n must be >= 2 and --steps >= 1, got n={settings.n}, steps={settings.steps}")
    policy = load_policy(None) if policy is None else policy
    if policy.k >= settings.n:
        raise DemoError(f"the policy looks at k = {policy.k} neighbours: --n must be larger than {policy.k}")
    opts = RenderOptions(width=settings.width, height=settings.height, fps=settings.fps, every=settings.every,
                         overwrite=True)  # the default view frames the whole run
    spec = load_robot(settings.robot)
    scenario = robot_scenario(spec, settings.n, steps=settings.steps)
    prepare_folder(out, force)
    video, sbs, val_dir = out / "pybullet.mp4", out / "side_by_side.mp4", out / "validation"
    # the avoidance layer as validate runs it (on where robots are validated), in the videos too
    from evaluation.validate import VALIDATE_SAFETY

    render = render_pybullet(policy, scenario, video, robot=settings.robot, steps=settings.steps, seed=seed,
                             opts=opts, side_by_side=sbs, progress=progress, safety=VALIDATE_SAFETY)
    # the demo's run is short and on few seeds: validate keeps its length (with a warning) and its
    # verdicts say INCONCLUSIVE where 2 seeds or a run without arrivals cannot decide
    report = validate(policy, settings.robot, n=settings.n, seeds=settings.seeds, steps=settings.steps,
                      out_dir=val_dir, progress=progress, workers=settings.workers, force=True, short_run="warn", video=sbs,
                      safety=VALIDATE_SAFETY)
    summary = {
        "folder": str(out),
        "files": {"pybullet_video": str(video), "side_by_side_video": str(sbs), **report.get("files", {})},
        "robot": spec.name, "n": settings.n, "steps": settings.steps, "seconds_simulated": settings.steps * scenario.dt,
        "renderer": render.get("renderer"), "renderer_reason": render.get("renderer_reason"),
        "frames": render["frames"], "size": render["size"], "fps": settings.fps, "every": settings.every,
        "video_run": _key_figures(render.get("summary", {}), scenario.dt),
        "twin_run": _key_figures(render.get("twin_summary", {}), scenario.dt),
        "validation": {"passed": report.get("passed"), "outcome": report.get("outcome"), "seeds": report.get("seeds"),
                       "summary": report.get("summary"),
                       "verdicts": [v.get("line") for v in report.get("verdicts", [])]},
        "physics": render.get("physics", {}), "safety": report.get("safety", {}).get("line"),
        "policy_provenance": policy.provenance,
        "wall_seconds": round(time.perf_counter() - t0, 1),
    }
    atomic_write_text(out / "demo.json", json.dumps(summary, indent=1, default=str) + "\n")
    summary["files"]["summary"] = str(out / "demo.json")
    return summary


def _key_figures(s: dict[str, Any], dt: float) -> dict[str, Any]:
    keys = ("polarization_aligned", "polarization_steady_mean", "elongation_steady", "elongation_peak",
            "arrived_fraction", "final_centroid_distance")
    out = {k: (round(s[k], 3) if isinstance(s.get(k), float) else s.get(k)) for k in keys if k in s}
    fa = s.get("first_arrival")
    out["first_arrival_s"] = None if fa is None else round(fa * dt, 1)
    return out


def format_summary(s: dict[str, Any]) -> str:
    """The lines ``pssim demo`` prints."""
    lines = [f"demo written to {s['folder']}/ in {s['wall_seconds']:.0f} s "
             f"({s['n']} x {s['robot']}, {s['steps']} steps = {s['seconds_simulated']:.0f} s simulated; "
             f"renderer {s['renderer']}: {s['renderer_reason']})"]
    for key, label in (("html", "report (open this)"), ("pybullet_video", "PyBullet video"),
                       ("side_by_side_video", "side-by-side video"), ("markdown", "validation report"),
                       ("summary", "summary")):
        if key in s["files"]:
            lines.append(f"  {label:20s} {s['files'][key]}")
    for run, label in (("video_run", "PyBullet"), ("twin_run", "point-agent twin")):
        f = s[run]
        if f:
            lines.append(f"  {label:20s} polarization@t100 {f.get('polarization_aligned', float('nan')):.3f}  "
                         f"elongation (steady) {_fmt(f.get('elongation_steady'))}  "
                         f"arrived {_fmt(f.get('arrived_fraction'))}  first arrival {_fmt(f.get('first_arrival_s'))} s")
    if s.get("safety"):
        lines.append(f"  {s['safety']} (both worlds, videos and validation)")
    v = s["validation"]
    lines.append(f"  validation on seeds {v['seeds']}: {v.get('outcome') or ('PASS' if v['passed'] else 'NOT PASSED')}")
    lines.extend(f"    {ln}" for ln in v["verdicts"] if ln)
    return "\n".join(lines)


def _fmt(x) -> str:
    return "-" if x is None else (f"{x:.2f}" if isinstance(x, float) else str(x))
