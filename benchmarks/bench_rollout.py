"""Frozen-policy rollouts through the World interface (what ``pssim evaluate`` runs): agent-steps/s.

``python benchmarks/bench_rollout.py [--json]``; a benchmark, not a test. Best of 3 per size,
at the paper's start density (R0 grows with sqrt(N)). Works on this tree and on older
checkouts (run it with ``PYTHONPATH=OLD_TREE`` to compare in the same session).
"""

import argparse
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
    out = {}
    for n, steps in SIZES:
        sc = ScenarioConfig(N=n, R0=300.0 * math.sqrt(n / 50), steps=steps)
        rollout(KinematicWorld(sc), Policy(H), 5, seed=0)  # compile / warm up
        best = math.inf
        for r in range(3):
            t = time.perf_counter()
            rollout(KinematicWorld(sc), Policy(H), steps, seed=r)
            best = min(best, time.perf_counter() - t)
        out[n] = n * steps / best
    if args.json:
        sys.stdout.write(json.dumps(out) + "\n")
    else:
        for n, rate in out.items():
            sys.stdout.write(f"N={n:<6d} {rate:12,.0f} agent-steps/s\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
