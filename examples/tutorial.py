"""The pssim tutorial as one script: train a PS policy, evaluate it, validate it on a robot, export it.

    python examples/tutorial.py --out tutorial_out                 # the full size (a few minutes)
    python examples/tutorial.py --out tutorial_out --small         # seconds (what the test suite runs)

Each step is the Python API behind one command (``pssim train``, ``evaluate``, ``validate``,
``export``); docs/tutorial.md walks through it. Validation needs the physics extra (PyBullet);
without it the script says so and skips that step.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path


def main(argv: list[str] | None = None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="tutorial_out", help="output folder (default tutorial_out)")
    ap.add_argument("--small", action="store_true", help="a tiny size that runs in seconds")
    args = ap.parse_args(argv)
    out = Path(args.out)
    small = args.small
    result: dict = {}

    # 1. Train: the 'quick' preset, made smaller or kept, into out/train (one folder per run).
    from pssim.config import load_preset
    from pssim.training import train

    cfg = load_preset("quick")
    if small:
        cfg = cfg.replace(scenario={"N": 10, "steps": 200}, agent={"k": 3},
                          training={"runs": 1, "episodes": 2, "snapshots": [], "checkpoint_every": 1})
    train(cfg, out / "train", force=True, progress=False)
    from pssim.policy import load_policy

    policy = load_policy(out / "train" / "run_000" / "policy.json")
    print(f"1. trained {cfg.training.runs} run(s) x {cfg.training.episodes} episodes -> {out / 'train'}")

    # 2. Inspect and evaluate the frozen policy on held-out seeds in the point-agent world.
    from evaluation.evaluate import evaluate_policy
    from pssim.interpret import inspect_policy

    info = inspect_policy(policy)
    ev_scenario = cfg.replace(scenario={"steps": 300}).scenario if small else load_preset("paper").scenario
    ev = evaluate_policy(policy, ev_scenario, 2 if small else 10, ev_scenario.steps, out / "evaluate", force=True,
                         first_seed=1000, progress=False, figures=not small)
    result["entropy"] = info["average_entropy"]
    result["success_rate"] = ev["success_rate"]
    print(f"2. entropy {info['average_entropy']:.3f}; success rate {ev['success_rate']:.2f} on {ev['n_seeds']} seeds")

    # 3. Validate on e-pucks in PyBullet against the point-agent twin (the policy's k must be < n).
    try:
        import pybullet  # noqa: F401
    except ImportError:
        print("3. skipped: validation needs pip install 'pssim[physics]'")
    else:
        from evaluation.validate import validate

        rep = validate(policy, "epuck", n=max(policy.k + 2, 5 if small else 20), seeds=1 if small else 10,
                       steps=30 if small else None, out_dir=out / "validate", progress=False, force=True,
                       short_run="warn", calibrate=not small)
        result["validation"] = rep["outcome"]
        print(f"3. validation on e-pucks: {rep['outcome']} ({out / 'validate' / 'validation.md'})")

    # 4. Export for a microcontroller (C header) and a spreadsheet (CSV).
    from pssim.export import export_policy

    files = export_policy(policy, ["c", "csv"], out / "export", force=True)
    result["export"] = [str(f) for f in (files.values() if isinstance(files, dict) else files)]
    print(f"4. exported: {', '.join(result['export'])}")
    (out / "tutorial.json").write_text(json.dumps(result, indent=1, default=str) + "\n")
    return result


if __name__ == "__main__":
    main()
