"""RolloutResult.summary windows, on hand-made series with known answers.

The README's headline numbers are the steady-window median elongation (align_step .. 80% of
the first arrival, both ends included) and the peak elongation before arrival (align_step ..
first arrival, both ends included). Every test below plants values so that moving a window
edge by one step, or reading the wrong statistic, changes the answer.
"""

import numpy as np
import pytest

from pssim.rollout import RolloutResult


def make(steps=100, align=10, arrivals=(50, 60), elong=None, pol=None):
    n = len(arrivals)
    t = np.arange(steps + 1)
    return RolloutResult(
        seed=7, t=t,
        polarization=np.full(steps + 1, 0.5) if pol is None else np.asarray(pol, float),
        elongation=np.ones(steps + 1) if elong is None else np.asarray(elong, float),
        centroid_distance=np.linspace(100.0, 0.0, steps + 1),
        arrival_step=np.asarray(arrivals, dtype=np.int64),
        path_length=np.full(n, 10.0), state_counts=np.zeros(9, np.int64), action_counts=np.zeros(15, np.int64),
        align_step=align, path_to_arrival=np.where(np.asarray(arrivals) >= 0, 5.0, np.nan))


def ramp_inside(lo, hi, steps=100, outside=1000.0):
    """elongation[i] = i on [lo, hi], ``outside`` elsewhere: any other window changes the median."""
    e = np.full(steps + 1, outside)
    e[lo:hi + 1] = np.arange(lo, hi + 1)
    return e


# -- steady window ------------------------------------------------------------------------
def test_steady_window_is_align_step_to_80_percent_of_first_arrival():
    # first arrival 50 -> steady window [10, 40]; ramp 10..40 has median 25. A window one step
    # shorter or longer on either side gives 24.5 or 25.5 (or 26 with both outside spikes).
    s = make(arrivals=(60, 50, 70), elong=ramp_inside(10, 40)).summary()
    assert s["steady_window"] == [10, 40]
    assert s["elongation_steady"] == 25.0


def test_steady_window_rounds_80_percent_down():
    s = make(arrivals=(57,), elong=ramp_inside(10, 45)).summary()  # 0.8 * 57 = 45.6 -> 45, not 46
    assert s["steady_window"] == [10, 45]
    assert s["elongation_steady"] == 27.5


@pytest.mark.parametrize("spike_at", [9, 41])
def test_spike_one_step_outside_steady_window_does_not_count(spike_at):
    e = np.ones(101)
    e[10:41] = np.r_[np.full(16, 2.0), np.full(15, 3.0)]  # median exactly 2.0 on [10, 40] (31 values)
    e[spike_at] = 3.0  # would move the median to 2.5 if counted
    s = make(arrivals=(50,), elong=e).summary()
    assert s["elongation_steady"] == 2.0


def test_steady_polarization_mean_uses_the_same_window():
    pol = np.zeros(101)
    pol[10:41] = 1.0
    s = make(arrivals=(50,), pol=pol).summary()
    assert s["polarization_steady_mean"] == 1.0
    pol[41] = pol[9] = 0.0
    pol[40] = 0.0
    assert make(arrivals=(50,), pol=pol).summary()["polarization_steady_mean"] == pytest.approx(30 / 31)


def test_steady_window_is_never_empty_when_arrival_is_soon_after_alignment():
    # 0.8 * 12 = 9 < align_step: the window keeps two steps, [align, align + 1]
    s = make(arrivals=(12,), elong=ramp_inside(10, 11)).summary()
    assert s["steady_window"] == [10, 11]
    assert s["elongation_steady"] == 10.5


# -- peak ---------------------------------------------------------------------------------
def test_peak_is_the_max_from_align_step_to_first_arrival_inclusive():
    e = np.ones(101)
    e[50] = 7.0  # at the first arrival itself: counts
    e[51] = 99.0  # one step after: must not count
    e[9] = 99.0  # one step before align_step: must not count
    s = make(arrivals=(50, 80), elong=e).summary()
    assert s["elongation_peak"] == 7.0 and s["elongation_peak_step"] == 50


def test_peak_at_align_step_counts():
    e = np.ones(101)
    e[10] = 4.0
    e[9] = 99.0
    s = make(arrivals=(50,), elong=e).summary()
    assert s["elongation_peak"] == 4.0 and s["elongation_peak_step"] == 10


def test_peak_is_not_the_steady_median():
    e = ramp_inside(10, 50)
    s = make(arrivals=(50,), elong=e).summary()
    assert s["elongation_peak"] == 50.0 and s["elongation_peak_step"] == 50
    assert s["elongation_steady"] == 25.0  # window [10, 40]


# -- alignment, arrivals, success -----------------------------------------------------------
def test_polarization_is_read_at_align_step():
    pol = np.linspace(0.0, 1.0, 101)
    pol[10] = 0.97
    s = make(align=10, pol=pol).summary()
    assert s["align_step"] == 10 and s["polarization_aligned"] == 0.97
    assert s["polarization_t0"] == 0.0 and s["polarization_final"] == 1.0
    s = make(align=25, pol=pol).summary()
    assert s["align_step"] == 25 and s["polarization_aligned"] == pol[25]


def test_align_step_past_the_end_is_clamped():
    pol = np.linspace(0.0, 1.0, 31)
    s = make(steps=30, align=100, arrivals=(-1,), pol=pol, elong=np.ones(31)).summary()
    assert s["align_step"] == 30 and s["polarization_aligned"] == 1.0


def test_first_and_last_arrival_and_success():
    s = make(arrivals=(70, 50, 60)).summary()
    assert s["first_arrival"] == 50 and s["last_arrival"] == 70
    assert s["success"] is True and s["arrived_fraction"] == 1.0
    assert s["seed"] == 7 and s["steps"] == 100


def test_partial_arrival_is_no_success_and_has_no_last_arrival():
    s = make(arrivals=(60, -1, 50, 70)).summary()
    assert s["first_arrival"] == 50 and s["last_arrival"] is None
    assert s["success"] is False and s["arrived_fraction"] == 0.75


def test_arrival_at_step_zero_counts():
    s = make(arrivals=(0, 0)).summary()
    assert s["first_arrival"] == 0 and s["success"] is True


def test_no_arrival_windows_run_to_the_end():
    e = ramp_inside(10, 100)
    e[100] = 500.0  # the last step is in both windows
    s = make(arrivals=(-1, -1), elong=e).summary()
    assert s["first_arrival"] is None and s["last_arrival"] is None
    assert s["success"] is False and s["arrived_fraction"] == 0.0
    assert s["steady_window"] == [10, 100]
    assert s["elongation_steady"] == 55.0  # median of 10..99 and 500 (91 values)
    assert s["elongation_peak"] == 500.0 and s["elongation_peak_step"] == 100
    assert s["mean_path_to_arrival"] is None


def test_extra_figures_are_merged():
    r = make()
    r.extra["tipped_robots"] = 2
    assert r.summary()["tipped_robots"] == 2


def test_arrival_before_alignment_has_no_steady_window():
    s = make(arrivals=(5, 8), elong=ramp_inside(0, 100)).summary()
    assert s["elongation_peak"] is None
    assert s["elongation_steady"] is None and s["steady_window"] is None
