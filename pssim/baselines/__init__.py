"""Baselines of the paper's Section 3.3 (the weighted Vicsek model and a DQN) and a target seeker.

All are controllers for :func:`pssim.rollout.rollout` (attribute ``m`` and
``decide(obs, act_rng, noise) -> (turns, states, actions)``), so they run in the same worlds,
with the same percept noise, seeds and metrics as the PS policy.

- :class:`pssim.baselines.vicsek.VicsekController`: rule-based, continuous headings.
- :class:`pssim.baselines.seeker.SeekerController`: hand-set, turns towards the target by at
  most theta_max and ignores its neighbours (what convergence alone does to the queue measures).
- :class:`pssim.baselines.dqn.DQNController`: a frozen Q-network (numpy only) trained by
  :func:`pssim.baselines.dqn.train_dqn` on the PS percept (9 one-hot states), the PS reward
  and the PS action set.
"""

from .seeker import SeekerController
from .vicsek import VicsekController

__all__ = ["SeekerController", "VicsekController"]
