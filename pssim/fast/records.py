"""The fused loops' state as a few typed records (issue 22, item 4).

Numba compiles a ``namedtuple`` of arrays and scalars into a typed record (its fields are read
like attributes at no cost at run time), so the training episode
(:func:`pssim.fast.episode.episode_loop`) and the frozen rollout
(:func:`pssim.fast.rollout.rollout_loop`) take their state as a few records (:class:`Swarm`,
:class:`Motion`, :class:`Sensing`; the episode's :class:`Learning` and :class:`Trace`, the
rollout's :class:`Metrics`) instead of about 60 positional arguments each (the loops unpack
them into locals on entry). The step itself stays written out in each loop: a shared inlined
helper for the per-agent action and move, or for the percept states with the :class:`Sensing`
record, made training 2-7% slower in same-run benchmarks (docs/speed.md, "Records").
"""

from __future__ import annotations

from collections import namedtuple

#: the agents' state both loops update in place: positions and heading vectors (N,), the
#: neighbour sets (N, k) and ``have_nbrs`` (int64[1], 1 once they hold last step's sets), the
#: state and action counts (9,), (m,)
Swarm = namedtuple("Swarm", ["px", "py", "hx", "hy", "nbrs", "have_nbrs", "scount", "acount"])
#: the world's and the percept's constants: each action's cos and sin (m,), the target at
#: t = 0 and its velocity, the control period, the step length v dt, the percept threshold
Motion = namedtuple("Motion", ["cos_a", "sin_a", "tx", "ty", "vx", "vy", "dt", "step", "cos_th", "theta_th"])
#: the training episode's learning (:func:`pssim.fast.episode.episode_loop` documents each)
Learning = namedtuple("Learning", ["learn", "q", "lazy", "gamma", "h_min", "div_n", "w_d", "w_o", "sign_dist",
                                   "cos_before", "G", "scale", "acc", "dprev", "arrived", "rules", "rstate"])
#: the training episode's trace: positions, headings and (state, action) after every step
Trace = namedtuple("Trace", ["do_trace", "trace_p", "trace_h", "trace_sa"])
#: the frozen rollout's measures (:func:`pssim.fast.rollout.rollout_loop` documents each)
Metrics = namedtuple("Metrics", ["P", "Hd", "Pold", "arrival", "path", "path_at_arrival", "arrival_r2", "eps",
                                 "cent", "pol", "elo", "cdist", "centroid", "order", "tdist", "nn", "rec_every",
                                 "rec_p", "rec_h"])
#: a perception model as the loops take it (:meth:`pssim.perception.KernelPerception.record`):
#: ``perceive`` (False: the exact percept), the range (``use_range``, ``r2`` squared, m^2), the
#: draws' settings (``use_loss``, ``loss_thr``, ``use_berr``, ``btab``, ``use_terr``, ``ttab``)
#: and generators' state ``pst``, the per-step scratch (``lost``, ``bc``, ``bs``, ``tc``,
#: ``ts``), the kNN's squared distances ``nd2``, the latency ``lat`` in steps and the ring of
#: sensed percepts ``ring`` (lat + 1, N, 6); the state and the ring persist across calls
Sensing = namedtuple("Sensing", ["perceive", "use_range", "r2", "use_loss", "loss_thr", "use_berr", "btab",
                                 "use_terr", "ttab", "pst", "lost", "bc", "bs", "tc", "ts", "nd2", "lat", "ring"])


__all__ = ["Swarm", "Motion", "Learning", "Trace", "Metrics", "Sensing"]
