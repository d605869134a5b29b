"""pssim: interpretable swarm navigation with Projective Simulation.

The core package (numpy and numba only; it imports neither PyBullet, OpenCV, ``robots``
nor ``evaluation``):

- :mod:`pssim.model`: the reference model, one numpy function per equation of
  ``docs/model.md``; the specification the rest is tested against;
- :mod:`pssim.fast`: the same equations compiled with numba (kNN, per-step primitives,
  the fused episode, frozen decisions, rollout metrics);
- :mod:`pssim.world`, :mod:`pssim.kinematic`: the ``World`` interface and the point-agent world;
- :mod:`pssim.episode`, :mod:`pssim.training`, :mod:`pssim.rollout`: one fast episode, many
  training runs (logs, checkpoints, resume), frozen-policy rollouts with metrics and observers;
- :mod:`pssim.runner`: the one parallel runner (processes or dask.distributed);
- :mod:`pssim.config`, :mod:`pssim.policy`, :mod:`pssim.fileio`: configs, the policy file,
  output folders and CSV;
- :mod:`pssim.interpret`, :mod:`pssim.bench`, :mod:`pssim.baselines`: reading an H, speed,
  the Vicsek and DQN baselines; :mod:`pssim.cli`: the command line (the one top layer).
"""

__version__ = "0.1.0"
