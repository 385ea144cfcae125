"""analysis._fast_median.median is np.median, bit for bit, on every input."""

from __future__ import annotations

import numpy as np
import pytest

from heaparchive.analysis._fast_median import median


def _same(a):
    want, got = np.median(a), median(a)
    assert type(got) is type(want)
    assert np.array_equal(np.asarray(got), np.asarray(want), equal_nan=True)
    assert np.signbit(got) == np.signbit(want)


@pytest.mark.parametrize("n", list(range(1, 40)) + [127, 128, 255, 256, 1001])
def test_random_arrays_of_every_small_size(n):
    rng = np.random.default_rng(n)
    for a in (rng.standard_normal(n), rng.integers(-3, 4, n).astype(float), rng.random(n) * 1e300,
              np.abs(rng.standard_normal(n)) * 1e-300):
        _same(a)


def test_signed_zeros_ties_and_infinities():
    for a in ([-0.0], [0.0], [-0.0, -0.0], [-0.0, 0.0], [0.0, -0.0, 1.0], [-0.0, 1.0, -0.0, 2.0],
              [np.inf, -np.inf], [np.inf, 1.0, np.inf], [-np.inf, -np.inf, 5.0, 5.0], [1e308, 1e308],
              [5.0] * 6, [-1e-320, 1e-320]):
        _same(np.array(a))


def test_nan_and_other_inputs_are_numpys_own():
    _same(np.array([1.0, np.nan, 2.0]))
    _same(np.array([np.nan]))
    _same(np.array([3, 1, 2]))                      # integers
    _same(np.array([1.0, 2.0], dtype=np.float32))
    _same(np.arange(6.0).reshape(2, 3))             # 2-D
    _same(np.arange(5.0)[::2])                      # a strided view
    assert median([3.0, 1.0, 2.0]) == np.median([3.0, 1.0, 2.0])
    with pytest.warns(RuntimeWarning):
        assert np.isnan(median(np.array([])))


def test_the_input_is_not_reordered():
    a = np.array([3.0, 1.0, 2.0, 0.0])
    median(a)
    assert a.tolist() == [3.0, 1.0, 2.0, 0.0]
