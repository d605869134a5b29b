"""The fast path (numba, and C for one kernel): the equations of :mod:`pssim.model` compiled,
for training and rollouts.

- :mod:`pssim.fast.knn` - k nearest neighbours (brute force and grid, the same sets); the brute
  force is C (``_cknn.c``, built at install, loaded by :mod:`pssim.fast.cknn`, called from numba
  by name);
- :mod:`pssim.fast.step` - per-step primitives: percept, action draw, turn and move, reward,
  glow, H update;
- :mod:`pssim.fast.episode` - the fused episode loop (learning or frozen);
- :mod:`pssim.fast.decide` - one frozen decision for all agents (World-interface rollouts);
- :mod:`pssim.fast.measure` - the rollout's per-step group metrics;
- :mod:`pssim.fast.rollout` - the fused frozen rollout of the point-agent world (decisions,
  moves and those metrics in one loop), which :func:`pssim.rollout.rollout` takes when it is
  equivalent to the World interface.

Only compiled kernels live here; seeding, random numbers and result records are in
:mod:`pssim.episode` and :mod:`pssim.rollout`. Tested against :mod:`pssim.model` in
``tests/test_fast_equivalence.py``.
"""

from .cache import refresh_stale_caches as _refresh

_refresh()  # numba would keep a kernel compiled against an older version of another file
