"""The reference repair (`measure.reference_repair`): the smooth fill that replaces an
object frozen into the reference, and the repair of a reference on known scenes."""

from __future__ import annotations

import cv2
import numpy as np

from heaparchive.measure.reference_repair import _fill_from_surroundings, repaired_reference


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


def _heap_change(shape=(160, 200), contrast=60.0):
    """The change a sand frame shows over an empty reference: a heap at the
    wall (column 0) of `contrast` grey levels, nothing elsewhere."""
    ny, nx = shape
    rows = np.arange(ny)[:, None]
    height = np.clip(90.0 - 0.6 * np.arange(nx), 0, None)[None, :]
    return np.where(rows >= ny - height, contrast, 0.0).astype(np.float32)


def _repair(ref, change, contrast=60.0):
    band = (slice(150, 158), slice(3, 40))
    return repaired_reference(ref, change, 1, contrast, band, px_per_cm=16.0, noise=1.0, n_ref=9)


def test_a_clean_reference_is_left_as_it_is():
    img, _ = _plate()
    out = _repair(img, _heap_change())
    assert np.array_equal(out.ref, img) and out.n_repaired_px == 0 and out.contrast_map is None


def test_an_object_frozen_under_the_heap_is_filled_from_the_plate_around_it():
    img, _ = _plate()
    ref = img.copy()
    ref[120:150, 10:40] = img[120:150, 10:40] + 60.0  # bright object, gone by the sand frame
    change = _heap_change()
    change[120:150, 10:40] -= 60.0  # the sand there is no brighter than the object was
    out = _repair(ref, change)
    assert out.n_repaired_px >= 30 * 30
    assert np.abs(out.ref[122:148, 12:38] - img[122:148, 12:38]).max() < 8.0
    far = np.zeros(img.shape, bool)
    far[:, 100:] = True
    assert np.array_equal(out.ref[far], ref[far])
