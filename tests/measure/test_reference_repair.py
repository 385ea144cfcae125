"""The smooth fill that replaces an object frozen into the reference."""

from __future__ import annotations

import cv2
import numpy as np

from heaparchive.measure.reference_repair import _fill_from_surroundings


def _plate():
    yy, xx = np.mgrid[0:160, 0:200].astype(np.float32)
    img = 120.0 + 0.4 * xx - 0.2 * yy  # uneven light: a smooth ramp
    hole = np.zeros(img.shape, bool)
    hole[40:120, 50:110] = True
    return img, hole


def test_fill_follows_a_smooth_background():
    img, hole = _plate()
    obj = img.copy()
    obj[hole] = 20.0  # the object frozen into the reference
    out = _fill_from_surroundings(obj, hole)
    assert np.array_equal(out[~hole], obj[~hole])  # known pixels untouched
    assert np.abs(out[hole] - img[hole]).max() < 12.0
    assert np.abs(out[hole] - img[hole]).mean() < 5.0


def test_a_dark_rim_left_outside_the_hole_does_not_spread_into_it():
    img, hole = _plate()
    obj = img.copy()
    obj[hole] = 20.0
    obj[40:120, 110:112] = 5.0  # the object's outline, 2 px, just outside the hole
    out = _fill_from_surroundings(obj, hole)
    telea = cv2.inpaint(obj, hole.astype(np.uint8), 3, cv2.INPAINT_TELEA)
    err = np.abs(out[hole] - img[hole])
    err_telea = np.abs(telea[hole] - img[hole])
    assert err.mean() < 6.0 and err.mean() < 0.2 * err_telea.mean()


def test_nothing_to_fill_or_nothing_known():
    img, hole = _plate()
    assert np.array_equal(_fill_from_surroundings(img, np.zeros_like(hole)), img)
    all_hole = np.ones_like(hole)
    assert np.array_equal(_fill_from_surroundings(img, all_hole), img)
