"""pssim: interpretable swarm navigation with Projective Simulation.

The core package: configs, the ``World`` interface and the point-agent world, the percept,
the shared H-matrix policy and its learning rule, training and metrics (numpy and numba only).
"""

__version__ = "0.1.0"
