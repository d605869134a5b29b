"""The RL libraries of the ``rl`` extra, with one clear line when they are missing."""

from __future__ import annotations

from ..errors import PssimError


class MissingExtraError(PssimError, ImportError):
    """PettingZoo or Gymnasium is not installed."""


try:
    import gymnasium
    from gymnasium import spaces
    from pettingzoo import ParallelEnv
except ImportError as exc:  # pragma: no cover - the suite runs with every extra installed
    raise MissingExtraError(f"pssim.envs needs PettingZoo and Gymnasium ({exc.name} is missing): "
                            "install pssim[rl] (pip install pettingzoo gymnasium)") from None

__all__ = ["MissingExtraError", "ParallelEnv", "gymnasium", "spaces"]
