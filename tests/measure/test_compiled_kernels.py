"""The compiled kernels against independent truth: numpy, OpenCV and scipy on
random inputs and odd strides, and profiles whose clean-up is known."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from scipy import ndimage

from heaparchive.definitions import mean_slope_deg
from heaparchive.measure import _profile, _scan
from heaparchive.measure._median import median_and_mad, nan_block_median, nan_median_filter
from heaparchive.measure.params import MeasureParams
from heaparchive.measure.quantities import mean_slope_deg_batch, series_from_heights
from heaparchive.measure.surface import clean_heights_px


@pytest.mark.parametrize("n", [1, 2, 3, 8, 9])
def test_median_and_mad_equal_numpy_on_a_mirrored_view(n):
    rng = np.random.default_rng(n)
    stack = rng.integers(0, 256, (n, 37, 61), dtype=np.uint8)[:, :, 3:58][:, :, ::-1]
    med, mad = median_and_mad(stack)
    ref = np.median(stack, axis=0)
    assert np.array_equal(med, ref.astype(np.float32))
    np.testing.assert_allclose(mad, np.median(np.abs(stack - ref), axis=0), atol=1e-6)


def test_nan_block_median_and_filter_equal_nanmedian():
    rng = np.random.default_rng(1)
    img = rng.normal(size=(23, 30)).astype(np.float32)
    img[rng.random(img.shape) < 0.4] = np.nan
    img[:5, :5] = np.nan  # a block with no finite value
    cell = 4
    got = nan_block_median(img, cell)
    pad = np.full((24, 32), np.nan, np.float32)
    pad[:23, :30] = img
    with np.errstate(all="ignore"), pytest.warns(RuntimeWarning):
        ref = np.nanmedian(pad.reshape(6, cell, 8, cell).transpose(0, 2, 1, 3).reshape(6, 8, -1), axis=2)
    np.testing.assert_allclose(got, ref, rtol=1e-6, equal_nan=True)
    f = nan_median_filter(np.ascontiguousarray(got), 1)
    i, j = 2, 3
    with np.errstate(all="ignore"):
        assert f[i, j] == pytest.approx(float(np.nanmedian(got[i - 1:i + 2, j - 1:j + 2])), rel=1e-6)


@pytest.mark.parametrize("f", [1, 2, 4])
@pytest.mark.parametrize("mirrored", [False, True])
def test_block_mean_is_the_exact_block_average(f, mirrored):
    rng = np.random.default_rng(f)
    frame = rng.integers(0, 256, (50, 83), dtype=np.uint8)
    roi = frame[:, 2:81][:, ::-1] if mirrored else frame[:, 2:81]  # oriented ROI
    ny, nx = roi.shape
    nyc, nxc = ny // f, nx // f
    row_off = ny - nyc * f
    small = np.empty((nyc, nxc), np.float32)
    _scan.block_mean(roi[:, ::-1] if mirrored else roi, mirrored, row_off, f, small)
    o = roi[row_off:, : nxc * f].astype(np.float64)
    ref = o.reshape(nyc, f, nxc, f).mean(axis=(1, 3))
    np.testing.assert_allclose(small, ref, atol=1e-4)


def test_box3_equals_opencv_blur():
    rng = np.random.default_rng(3)
    img = rng.normal(100, 20, (17, 29)).astype(np.float32)
    ref = cv2.blur(img, (3, 3))
    tmp = np.empty_like(img)
    _scan.box3(img, tmp)
    np.testing.assert_allclose(img, ref, atol=1e-3)


@pytest.mark.parametrize("r", [1, 3, 7])
def test_running_min_max_equal_scipy_with_ends_ignored(r):
    rng = np.random.default_rng(r)
    x = rng.normal(size=53).astype(np.float32)
    k = 2 * r + 1
    m = ((x.size + 2 * r + k - 1) // k) * k
    bufs = [np.empty(m, np.float32) for _ in range(3)]
    lo, hi = np.empty_like(x), np.empty_like(x)
    _profile._running(x, r, True, lo, *bufs)
    _profile._running(x, r, False, hi, *bufs)
    np.testing.assert_array_equal(lo, ndimage.minimum_filter1d(x, k, mode="constant", cval=np.inf))
    np.testing.assert_array_equal(hi, ndimage.maximum_filter1d(x, k, mode="constant", cval=-np.inf))


PPC = 12.0  # px per cm: the clean-up filter is 13 columns wide, the wall zone 7 columns


def _clean(H, hsmooth_px=1, **kw):
    return clean_heights_px(H, PPC, MeasureParams(hsmooth_px=hsmooth_px, **kw))


def _ramp(n=1, nx=160):
    """A heap: a straight free surface falling from 100 px at the wall to its toe
    at column 125, the bare floor (0) beyond."""
    return np.repeat(np.maximum(0.0, 100.0 - 0.8 * np.arange(nx))[None, :], n, axis=0).astype(np.float32)


def test_a_smooth_surface_comes_out_unchanged():
    rng = np.random.default_rng(7)
    H = _ramp(6) + rng.normal(0, 0.1, (6, 160)).astype(np.float32)  # noise well below the 1.5 px threshold
    np.testing.assert_array_equal(_clean(H), H)
    np.testing.assert_array_equal(_clean(H[0]), H[0])  # one profile: same shape out


def test_narrow_spikes_and_holes_take_the_surface_around_them():
    H = _ramp(3)
    H[0, 60:63] += 30.0   # a jet, 3 columns
    H[1, 100:104] -= 25.0  # a hole, 4 columns
    H[2, 30:31] += 12.0
    H[2, 120:125] -= 8.0
    np.testing.assert_allclose(_clean(H), _ramp(3), atol=1e-4)


def test_a_jet_or_a_hole_at_the_wall_takes_the_line_fitted_outside_it():
    H = _ramp(3)
    H[0, :3] += 40.0  # a jet landing on the wall
    H[1, :4] = 0.0    # a hole at the wall
    H[2, 2:4] += 20.0  # a jet just off the wall, the wall side still visible
    np.testing.assert_allclose(_clean(H), _ramp(3), atol=1e-3)


def test_features_wider_than_the_filter_are_kept():
    H = np.full((2, 160), 50.0, np.float32)
    H[0, 60:90] += 20.0  # a step 30 columns wide
    H[1, 100:120] -= 15.0  # a trough 20 columns wide
    np.testing.assert_array_equal(_clean(H), H)


def test_without_the_filter_spikes_stay():
    H = _ramp(1)
    H[0, 60:63] += 30.0
    np.testing.assert_array_equal(_clean(H, jet_filter_cm=0.1), H)  # under 3 columns wide: no filter


@pytest.mark.parametrize("hs", [3, 4, 5])
def test_the_smoothing_is_a_box_mean_with_the_ends_replicated(hs):
    H = _ramp(1)
    out = _clean(H, hsmooth_px=hs)[0]
    a = hs // 2  # window [j - a, j - a + hs): on a straight line the mean is the line at its centre
    j = np.arange(a, 125 - hs + a + 1)
    np.testing.assert_allclose(out[j], 100.0 - 0.8 * (j - a + (hs - 1) / 2), atol=1e-4)
    assert np.all(out[130:] == 0.0)
    np.testing.assert_allclose(out, cv2.blur(H, (hs, 1), borderType=cv2.BORDER_REPLICATE)[0], atol=1e-4)


def test_theta_equals_the_definition_per_frame_nan_included():
    # read-only inputs (as from Zarr or a memory map) are accepted
    rng = np.random.default_rng(5)
    x = (np.arange(120) + 0.5) / 10.0
    H = np.maximum(0.0, 6.0 - 0.5 * x)[None, :] + rng.normal(0, 0.05, (6, 120))
    H[1, 40:50] = np.nan
    X = np.array([11.0, 11.0, 0.0, np.nan, 0.2, 12.0])
    for a in (H, x, X):
        a.flags.writeable = False
    got = mean_slope_deg_batch(H, x, X)
    ref = np.array([mean_slope_deg(x, H[i], X[i]) for i in range(6)])
    np.testing.assert_allclose(got, ref, rtol=1e-9, equal_nan=True)
    s = series_from_heights(H[[0, 5]], x, 10.0)
    assert s["theta"][0] == pytest.approx(mean_slope_deg(x, H[0], s["X"][0]), rel=1e-9)
    assert s["X"][0] == pytest.approx(12.0, abs=0.3)  # the toe of 6 - 0.5 x
    assert s["area"][0] == pytest.approx(float(np.sum(H[0])) / 10.0, rel=1e-12)


def test_area_and_apex_equal_their_formulas():
    from heaparchive.measure.quantities import apex_cm, area_cm2

    rng = np.random.default_rng(9)
    H = rng.random((5, 40)) * 3
    np.testing.assert_allclose(area_cm2(H, 0.1), H.sum(axis=1) * 0.1, rtol=1e-12)
    np.testing.assert_allclose(apex_cm(H), np.maximum(1.5 * H[:, 0] - 0.5 * H[:, 1], 0.0), rtol=1e-12)
    assert apex_cm(np.array([[-1.0]]))[0] == 0.0 and apex_cm(np.array([[2.0]]))[0] == 2.0  # one column
    assert apex_cm(np.zeros((3, 0))).tolist() == [0.0, 0.0, 0.0]  # no column


@pytest.mark.parametrize("n", [1, 4, 9])
def test_median_image_equals_numpy(n):
    from heaparchive.measure._median import median_image

    rng = np.random.default_rng(n)
    stack = rng.integers(0, 256, (n, 21, 33), dtype=np.uint8)[:, :, ::-1]
    assert np.array_equal(median_image(stack), np.median(stack, axis=0).astype(np.float32))
