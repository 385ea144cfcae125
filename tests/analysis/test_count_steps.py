"""The compiled step counter (`analysis._steps`) against the plain-Python loop it replaced."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from heaparchive.analysis import transition
from heaparchive.analysis.transition import TransitionParams


def _reference(t, Xs, sigma, p):
    """The Python loop of `_count_steps` before it was compiled (kept as the oracle)."""
    ok = np.isfinite(Xs)
    t, x = t[ok], Xs[ok]
    if x.size < 3:
        return 0
    step = max(p.step_sigma * sigma, p.step_min_cm)
    j0 = np.searchsorted(t, t - p.settle_s, side="left")
    level = float(np.median(x[: max(int(np.searchsorted(t, t[0] + p.settle_s)), 1)]))
    count, rising = 0, False
    for i in range(x.size):
        if not rising and x[i] > level + step:
            count += 1
            rising = True
        w = x[j0[i]:i + 1]
        if w.size >= 2 and float(w.max() - w.min()) <= 0.5 * step:
            cand = float(np.median(w))
            if rising:
                if cand > level + 0.5 * step:
                    level, rising = cand, False
            else:
                level = max(level, cand)
    return count


def _staircase(rng, n_steps, fps, noise, creep):
    t = np.arange(0, 4.0 * (n_steps + 1), 1 / fps)
    k = np.minimum((t // 4.0).astype(int), n_steps)
    x = 10 + 0.8 * k + creep * t + rng.normal(0, noise, t.size)
    return t, x


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**31), n_steps=st.integers(0, 12), fps=st.sampled_from([10.0, 25.0, 60.0]),
       noise=st.floats(0.0, 0.3), creep=st.floats(0.0, 0.05), nan_frac=st.floats(0.0, 0.2))
def test_compiled_count_matches_the_python_loop(seed, n_steps, fps, noise, creep, nan_frac):
    rng = np.random.default_rng(seed)
    t, x = _staircase(rng, n_steps, fps, noise, creep)
    x[rng.random(x.size) < nan_frac] = np.nan
    p = TransitionParams()
    sigma = max(noise, 1e-3)
    assert transition._count_steps(t, x, sigma, p) == _reference(t, x, sigma, p)


def test_clean_staircase_counts_its_steps():
    t, x = _staircase(np.random.default_rng(0), 7, 25.0, 0.0, 0.0)
    assert transition._count_steps(t, x, 0.01, TransitionParams()) == 7
