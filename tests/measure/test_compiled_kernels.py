"""The compiled kernels against independent references (numpy, OpenCV, scipy,
and the numpy formulation they replaced), on random inputs and odd strides."""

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


def _clean_reference(h: np.ndarray, ppc: float, p: MeasureParams) -> np.ndarray:
    """The OpenCV/numpy formulation the compiled clean-up replaced."""
    H = np.ascontiguousarray(np.atleast_2d(h), dtype=np.float32)
    n, nx = H.shape

    def fill(H, bad):
        cols = np.arange(H.shape[1])
        good = ~bad
        li = np.maximum.accumulate(np.where(good, cols, -1), axis=1)
        ri = np.minimum.accumulate(np.where(good, cols, H.shape[1])[:, ::-1], axis=1)[:, ::-1]
        has_l, has_r = li >= 0, ri < H.shape[1]
        rows = np.arange(H.shape[0])[:, None]
        hl, hr = H[rows, np.clip(li, 0, H.shape[1] - 1)], H[rows, np.clip(ri, 0, H.shape[1] - 1)]
        interp = np.where(has_l & has_r, hl + (hr - hl) * ((cols[None, :] - li) / np.maximum(ri - li, 1)),
                          np.where(has_l, hl, hr))
        return np.where(bad, np.where(has_l | has_r, interp, H), H).astype(np.float32)

    kw = int(round(p.jet_filter_cm * ppc))
    kw += kw % 2 == 0
    tol = max(0.08 * ppc, 1.5)
    if kw >= 3 and nx > 2 * kw:
        ker = np.ones((1, kw), np.uint8)
        O, C = cv2.morphologyEx(H, cv2.MORPH_OPEN, ker), cv2.morphologyEx(H, cv2.MORPH_CLOSE, ker)
        bad = ((H - O) > tol) | ((C - H) > tol)
        x1 = kw // 2 + 1
        bad[:, :x1] = False
        H = fill(H, bad)
        x2 = min(nx, x1 + max(3, int(round(p.apex_fit_cm * ppc))))
        xs = np.arange(x1, x2) + 0.5
        ys = H[:, x1:x2].astype(np.float64)
        w = (ys > 0).astype(np.float64)
        ok = w.sum(axis=1) >= 3
        sw = np.maximum(w.sum(axis=1), 1)
        xm, ym = (w * xs).sum(axis=1) / sw, (w * ys).sum(axis=1) / sw
        sxx = (w * (xs - xm[:, None]) ** 2).sum(axis=1)
        sxy = (w * (xs - xm[:, None]) * (ys - ym[:, None])).sum(axis=1)
        slope = np.minimum(np.where(sxx > 0, sxy / np.maximum(sxx, 1e-12), 0.0), 0.0)
        line = np.maximum(ym[:, None] + slope[:, None] * (np.arange(x1) + 0.5 - xm[:, None]), 0.0)
        zone = H[:, :x1].astype(np.float64)
        zbad = ((zone > line + tol) | (zone < line - max(0.3 * ppc, 3.0))) & ok[:, None]
        filled = fill(H[:, :x2], np.concatenate([zbad, np.zeros((n, x2 - x1), bool)], axis=1))[:, :x1]
        first_good = np.where(zbad.all(axis=1), x1, np.argmax(~zbad, axis=1))
        H[:, :x1] = np.where(np.arange(x1)[None, :] < first_good[:, None], line, filled).astype(np.float32)
    if p.hsmooth_px > 1:
        H = cv2.blur(H, (p.hsmooth_px, 1), borderType=cv2.BORDER_REPLICATE)
    return H


def test_clean_heights_equal_the_numpy_formulation():
    rng = np.random.default_rng(7)
    ppc, nx, n = 12.0, 160, 40
    x = np.arange(nx)
    base = np.maximum(0.0, 90 - 0.6 * x)[None, :] + rng.normal(0, 0.7, (n, nx))
    H = np.maximum(base, 0).astype(np.float32)
    for i in range(n):  # jets, holes, a jet at the wall, a hole at the wall
        j = rng.integers(0, nx - 8)
        H[i, j:j + rng.integers(1, 8)] += rng.choice([-25.0, 30.0])
        if i % 3 == 0:
            H[i, :3] += 40.0
        if i % 5 == 0:
            H[i, :4] = 0.0
    H = np.maximum(H, 0)
    for p in (MeasureParams(), MeasureParams(hsmooth_px=1), MeasureParams(hsmooth_px=4)):
        np.testing.assert_allclose(clean_heights_px(H, ppc, p), _clean_reference(H, ppc, p), atol=2e-4)
    np.testing.assert_allclose(clean_heights_px(H[0], ppc, MeasureParams()), _clean_reference(H[0], ppc, MeasureParams())[0],
                               atol=2e-4)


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
