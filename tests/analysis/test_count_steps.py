"""The step counter of the staircase (`transition._count_steps`, compiled in
`analysis._steps`) on staircases whose number of steps is known."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from heaparchive.analysis import transition
from heaparchive.analysis.transition import TransitionParams

P = TransitionParams()  # a step counts from max(6 sigma, 0.1 cm); levels settle over 0.15 s


def _staircase(rng, n_steps, fps, noise, creep, rise=0.8, plateau_s=4.0):
    """Plateaus of plateau_s seconds, each `rise` cm above the last (an instant
    avalanche), with a slow creep and Gaussian noise."""
    t = np.arange(0, plateau_s * (n_steps + 1), 1 / fps)
    k = np.minimum((t // plateau_s).astype(int), n_steps)
    x = 10 + rise * k + creep * t + rng.normal(0, noise, t.size)
    return t, x


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**31), n_steps=st.integers(0, 12), fps=st.sampled_from([10.0, 25.0, 60.0]),
       noise=st.floats(0.0, 0.01), creep=st.floats(0.0, 0.05), nan_frac=st.floats(0.0, 0.2))
def test_every_avalanche_of_a_staircase_is_counted_once(seed, n_steps, fps, noise, creep, nan_frac):
    # noise well inside the settled range (half a step of 0.3 cm), creep of at
    # most 0.2 cm per plateau: below a step, followed by the level
    rng = np.random.default_rng(seed)
    t, x = _staircase(rng, n_steps, fps, noise, creep)
    x[rng.random(x.size) < nan_frac] = np.nan
    assert transition._count_steps(t, x, 0.05, P) == n_steps


def test_clean_staircase_counts_its_steps():
    t, x = _staircase(np.random.default_rng(0), 7, 25.0, 0.0, 0.0)
    assert transition._count_steps(t, x, 0.01, P) == 7


def test_rises_below_the_step_height_are_not_steps():
    t, x = _staircase(np.random.default_rng(0), 7, 25.0, 0.0, 0.0, rise=0.25)
    assert transition._count_steps(t, x, 0.05, P) == 0  # step height 6 * 0.05 = 0.3 cm
    assert transition._count_steps(t, x, 0.03, P) == 7  # 0.18 cm


def test_slow_growth_is_followed_not_counted():
    t = np.arange(0, 30, 1 / 25)
    x = 10 + 0.2 * t  # 6 cm in all, 0.03 cm per settle window (a step: 0.1 cm)
    assert transition._count_steps(t, x, 0.01, P) == 0
    assert transition._count_steps(t, 10 + 1.0 * t, 0.01, P) > 0  # too fast to settle: steps


def test_a_rise_without_a_new_level_counts_once():
    # two quick rises with no settled level between them: one avalanche
    t = np.arange(0, 6, 1 / 25)
    x = np.where(t < 2, 10.0, np.where(t < 2.08, 11.0, 12.0))
    assert transition._count_steps(t, x, 0.01, P) == 1


def test_too_few_frames_count_nothing():
    assert transition._count_steps(np.array([0.0, 1.0]), np.array([1.0, 5.0]), 0.01, P) == 0
    assert transition._count_steps(np.arange(5.0), np.full(5, np.nan), 0.01, P) == 0
