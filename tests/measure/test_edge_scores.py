"""The calibration's compiled line scores give numpy's numbers bit for bit."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from heaparchive.measure._edge_scores import line_scores, pairwise_sum
from heaparchive.measure.calibration import _sample


@pytest.mark.parametrize("n", [0, 1, 7, 8, 9, 15, 16, 17, 127, 128, 129, 255, 256, 257, 300, 1000, 1025, 5000])
def test_pairwise_sum_is_numpy_sum(n):
    rng = np.random.default_rng(n)
    for _ in range(20):
        a = rng.standard_normal(n) * 10.0 ** rng.uniform(-4, 4, n)
        assert pairwise_sum(a) == np.sum(a)
    zeros = np.where(np.random.default_rng(n + 1).random(n) < 0.5, -0.0, 0.0)
    for a in (zeros, np.full(n, -0.0)):  # signed zeros: the same bits, not only an equal value
        assert np.array([pairwise_sum(a)]).view(np.uint64)[0] == np.array([np.sum(a)]).view(np.uint64)[0]


def _numpy_scores(grad, pos0, offs, slopes, s, s_ref, along_rows, min_ok):
    """The numpy definition: bilinear samples (`_sample`) of every line, the mean of the finite ones."""
    pos = pos0 + offs[None, :, None] + slopes[:, None, None] * (s[None, None, :] - s_ref)
    at = np.broadcast_to(s[None, None, :] - 0.5, pos.shape)
    vals = _sample(grad, pos - 1.0, at) if along_rows else _sample(grad, at, pos - 1.0)
    n_ok = np.sum(np.isfinite(vals), axis=2)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        mean = np.nanmean(vals, axis=2)
    return np.nan_to_num(np.where(n_ok >= min_ok, mean, 0.0))


@pytest.mark.parametrize("along_rows", [True, False])
def test_line_scores_are_numpys(along_rows):
    rng = np.random.default_rng(7 if along_rows else 8)
    for _ in range(12):
        H, W = (int(v) for v in rng.integers(40, 300, 2))
        grad = (rng.standard_normal((H, W)) * rng.uniform(0.1, 50)).astype(np.float32)
        n_along, n_across = (W, H) if along_rows else (H, W)
        # lines that leave the picture at either end, along and across, and a step along the edge
        s = np.arange(int(rng.integers(-20, 5)), n_along + int(rng.integers(-40, 20)), int(rng.integers(1, 4)),
                      dtype=float) + 0.5
        slopes = np.tan(np.radians(np.arange(-5, 5 + 1e-9, 0.25)))
        pos0 = float(rng.uniform(0, n_across))
        s_ref = float(rng.uniform(0, n_along))
        reach = float(rng.uniform(3, 40))
        offs = np.arange(-reach, reach + 0.25, 0.5)
        min_ok = max(8, s.size // 3)
        got = line_scores(grad, pos0, offs, slopes, s, s_ref, along_rows, min_ok)
        want = _numpy_scores(grad, pos0, offs, slopes, s, s_ref, along_rows, min_ok)
        assert np.array_equal(got, want)
        assert np.count_nonzero(want) > 0


def test_line_scores_of_a_step_edge_peak_on_it():
    grad = np.zeros((100, 120), np.float32)
    grad[59, :] = 10.0  # the boundary between rows 59 and 60: edge coordinate 60
    s = np.arange(10, 110, dtype=float) + 0.5
    offs = np.arange(-10, 10.25, 0.5)
    slopes = np.array([-0.01, 0.0, 0.01])
    got = line_scores(grad, 55.0, offs, slopes, s, 50.0, True, 8)
    a, k = np.unravel_index(np.argmax(got), got.shape)
    assert slopes[a] == 0.0 and offs[k] == 5.0 and got[a, k] == 10.0
