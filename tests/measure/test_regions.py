"""OpenCV hole filling (`measure._regions`) against scipy's, which it replaced in the background repair."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from scipy import ndimage

from heaparchive.measure._regions import fill_holes4, label4


@pytest.mark.parametrize("shape", [(120, 160), (37, 53), (1, 9), (9, 1), (2, 2)])
@pytest.mark.parametrize("density", [0.3, 0.5, 0.7])
def test_same_holes_and_regions_as_scipy(shape, density):
    rng = np.random.default_rng(hash((shape, density)) % 2**32)
    noise = rng.random(shape).astype(np.float32)
    m = (cv2.blur(noise, (5, 5)) if min(shape) >= 5 else noise) > density
    np.testing.assert_array_equal(fill_holes4(m), ndimage.binary_fill_holes(m))
    a, na = ndimage.label(m)
    b, nb = label4(m)
    assert nb == na
    # the same partition, numbered differently: label pairs map one to one
    pairs = set(zip(a.ravel().tolist(), b.ravel().tolist()))
    assert len(pairs) == na + int((~m).any())
    assert len({p for p, _ in pairs}) == len(pairs) == len({q for _, q in pairs})


def test_ring_and_diagonal_gap():
    m = np.zeros((7, 7), bool)
    m[1:6, 1:6] = True
    m[2:5, 2:5] = False  # a hole: filled
    assert fill_holes4(m)[3, 3]
    m2 = m.copy()
    m2[1, 1] = False  # a diagonal step does not connect a 4-connected hole to the border
    m2[2, 2] = False
    np.testing.assert_array_equal(fill_holes4(m2), ndimage.binary_fill_holes(m2))
    assert not fill_holes4(np.zeros((0, 4), bool)).size
