"""Frozen-policy rollouts as ``pssim evaluate`` runs them (``rollout()``): agent-steps/s.

``python benchmarks/bench_rollout.py [--json]``; a benchmark, not a test. Best of 3 per size,
at the paper's start density (R0 grows with sqrt(N)). On trees whose ``rollout()`` has a
``path`` argument (the fused rollout), the World interface (``path="world"``) is timed beside
it, alternating. Works on this tree and on older checkouts (run it with ``PYTHONPATH=OLD_TREE``
to compare in the same session).
"""

import argparse
import inspect
import json
import math
import sys
import time

import numpy as np

from pssim.config import ScenarioConfig
from pssim.kinematic import KinematicWorld
from pssim.policy import Policy
from pssim.rollout import rollout

SIZES = ((50, 2000), (100, 1000), (1000, 200), (10000, 30))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    H = np.random.default_rng(0).uniform(0.5, 2.0, (9, 15))
    paths = {"rollout": {}}
    if "path" in inspect.signature(rollout).parameters:
        paths["world"] = {"path": "world"}
    out = {name: {} for name in paths}
    for n, steps in SIZES:
        sc = ScenarioConfig(N=n, R0=300.0 * math.sqrt(n / 50), steps=steps)
        best = {name: math.inf for name in paths}
        for name, kw in paths.items():
            rollout(KinematicWorld(sc), Policy(H), 5, seed=0, **kw)  # compile / warm up
        for r in range(3):
            for name, kw in paths.items():
                t = time.perf_counter()
                rollout(KinematicWorld(sc), Policy(H), steps, seed=r, **kw)
                best[name] = min(best[name], time.perf_counter() - t)
        for name in paths:
            out[name][n] = n * steps / best[name]
    if args.json:
        sys.stdout.write(json.dumps(out) + "\n")
    else:
        for n in out["rollout"]:
            sys.stdout.write(f"N={n:<6d} rollout() {out['rollout'][n]:12,.0f} agent-steps/s"
                             + (f"   World interface {out['world'][n]:12,.0f}" if "world" in out else "") + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
