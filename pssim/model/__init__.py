"""The readable reference model: one numpy function per equation of ``docs/model.md``.

This package is the specification. The fast path (:mod:`pssim.fast`, numba) is tested
against it on fixed random numbers (identical decisions) and statistically over seeds
(``tests/test_fast_equivalence.py``). Nothing here is tuned for speed; everything is
float64 numpy, vectorised over agents where that keeps the equation legible.

=========================  ==========================================  ==================
equation                   function                                    docs/model.md
=========================  ==========================================  ==================
start state, target        :func:`initial_state`, :func:`target_at`    section 1
percept (9 states)         :func:`percept_states`                      section 2
action turn and move       :func:`action_turns_rad`, :func:`move`      section 3
action sampling            :func:`sample_actions`                      section 4
glow                       :func:`glow_update`                         section 5
H update                   :func:`h_update`                            section 6
reward                     :func:`rewards`                             section 7
polarization               :func:`polarization`                        section 8
elongation                 :func:`elongation`                          section 9
longitudinal order         :func:`longitudinal_order`                  section 15
entropy, certainty         :func:`average_entropy`, ...                section 10
one episode                :func:`run_episode`                         sections 1-7
=========================  ==========================================  ==================
"""

from .episode import EpisodeRecord, FixedRandom, StreamRandom, run_episode
from .learning import agent_rewards, episode_damping, glow_update, h_update, rewards
from .metrics import (aligned_box, average_certainty, average_entropy, elongation, longitudinal_order,
                      polarization, probability_table, row_entropies)
from .motion import action_turns_deg, action_turns_rad, initial_state, move, sample_actions, target_at
from .percept import (ALIGNED, LEFT, RIGHT, bin_angle, bin_vectors, knn_indices, neighbour_sum, percept_states,
                      signed_angle, wrap_angle)

__all__ = [
    "EpisodeRecord", "FixedRandom", "StreamRandom", "run_episode",
    "glow_update", "h_update", "rewards", "agent_rewards", "episode_damping",
    "aligned_box", "average_certainty", "average_entropy", "elongation", "longitudinal_order", "polarization",
    "probability_table", "row_entropies",
    "action_turns_deg", "action_turns_rad", "initial_state", "move", "sample_actions", "target_at",
    "ALIGNED", "LEFT", "RIGHT", "bin_angle", "bin_vectors", "knn_indices", "neighbour_sum", "percept_states",
    "signed_angle", "wrap_angle",
]
