"""Surface, background and series on hand-made frames with known heights."""

import pickle

import cv2
import numpy as np
import pytest

from heaparchive.definitions import mean_slope_deg
from heaparchive.measure import BackgroundModel, MeasureParams, measure_frames, surface_height_px
from scenes import Scene


def _setup(sc: Scene, X=12.0, theta=32.0, seed=1, n_bg=5, **render):
    rng = np.random.default_rng(seed)
    geo = sc.geometry()
    bgf = np.stack([sc.render(np.zeros(sc.W), rng, jet=False, apex_cm=0.0) for _ in range(n_bg)])
    truth = sc.triangle(X, theta)
    fr = sc.render(truth, rng, **render)
    bg = BackgroundModel.from_frames(bgf, geo, sand_frame=fr)
    return geo, bg, fr, sc.oriented(truth)


CASES = [
    dict(polarity=1),
    dict(polarity=-1, bg_level=190.0),
    dict(polarity=1, closed_wall="right", wall_col_px=307),
    dict(polarity=-1, bg_level=190.0, closed_wall="right", wall_col_px=307),
    dict(polarity=1, gradient=60.0, noise=6.0, texture=20.0),
    dict(polarity=-1, bg_level=170.0, contrast=40.0, noise=4.0),  # low contrast back-lit
    dict(polarity=1, jet_x_cm=0.8, jet_w_cm=0.4),  # jet away from the wall
    dict(polarity=1, container_gap_cm=0.6),  # container close above the apex
]


@pytest.mark.parametrize("kw", CASES, ids=[str(i) for i in range(len(CASES))])
def test_triangle_heap_numbers(kw):
    sc = Scene(**kw)
    geo, bg, fr, ht = _setup(sc)
    assert bg.polarity == sc.polarity
    assert bg.contrast == pytest.approx(sc.contrast, rel=0.25)
    out = measure_frames(fr[None], geo, bg)
    x = geo.x_cm(ht.size)
    h = out["height_cm"][0]
    assert h.dtype == np.float32 and h.shape == ht.shape
    err = np.abs(h - ht)
    assert np.median(err) < 0.02  # cm (0.2 px)
    assert np.percentile(err, 98) < 0.15
    area_t = ht.sum() / sc.px_per_cm
    assert out["area"][0] == pytest.approx(area_t, rel=0.01)
    assert out["X"][0] == pytest.approx(12.0, abs=0.12)
    assert out["theta"][0] == pytest.approx(mean_slope_deg(x, ht, 12.0), abs=0.15)
    assert out["apex"][0] == pytest.approx(12.0 * np.tan(np.radians(32.0)), abs=0.15)


def test_codec_blocks_and_grains_in_flight():
    sc = Scene(polarity=1)
    rng = np.random.default_rng(4)
    geo = sc.geometry()
    bgf = np.stack([sc.render(np.zeros(sc.W), rng, jet=False, apex_cm=0.0) for _ in range(5)])
    truth = sc.triangle(10.0, 34.0)
    fr = sc.render(truth, rng)
    # grains in flight: small bright blobs well above the surface
    for _ in range(30):
        c = int(rng.integers(20, 200))
        top = sc.floor_row_px - int(truth[c] * sc.px_per_cm) - int(rng.integers(5, 40))
        if top > 2:
            fr[top - 1 : top + 1, c : c + 2] = 230
    ok, buf = cv2.imencode(".jpg", fr, [cv2.IMWRITE_JPEG_QUALITY, 60])
    fr = cv2.imdecode(buf, cv2.IMREAD_GRAYSCALE)
    bgf = np.stack([cv2.imdecode(cv2.imencode(".jpg", b, [cv2.IMWRITE_JPEG_QUALITY, 60])[1], 0) for b in bgf])
    bg = BackgroundModel.from_frames(bgf, geo, sand_frame=fr)
    out = measure_frames(fr[None], geo, bg)
    ht = sc.oriented(truth)
    assert np.median(np.abs(out["height_cm"][0] - ht)) < 0.03
    assert out["X"][0] == pytest.approx(10.0, abs=0.15)
    assert out["area"][0] == pytest.approx(ht.sum() / sc.px_per_cm, rel=0.02)


def test_floor_row_a_little_off():
    """floor_row_px two rows too low: the ROI includes floor rows (background-like)."""
    sc = Scene(polarity=1)
    geo, bg, fr, ht = _setup(sc)
    from heaparchive.measure import CellGeometry

    g2 = CellGeometry(sc.px_per_cm, sc.floor_row_px + 2, sc.wall_col_px)
    rng = np.random.default_rng(1)
    bgf = np.stack([sc.render(np.zeros(sc.W), rng, jet=False, apex_cm=0.0) for _ in range(5)])
    bg2 = BackgroundModel.from_frames(bgf, g2, sand_frame=fr)
    out = measure_frames(fr[None], g2, bg2)
    # heights are now measured from 2 px lower: + 0.2 cm
    assert out["X"][0] == pytest.approx(12.0, abs=0.5)
    assert np.median(out["height_cm"][0][:100] - ht[:100]) == pytest.approx(0.2, abs=0.05)


def test_low_container_frozen_into_background_is_repaired():
    """Fixed-h runs: before the first grains the container rests ~1.5 cm above
    the floor, so the reference shows it where the heap will be."""
    for pol, level, cont in ((1, 70.0, 110.0), (-1, 190.0, 120.0)):
        sc = Scene(polarity=pol, bg_level=level, container_level=cont, container_gap_cm=1.5)
        rng = np.random.default_rng(2)
        geo = sc.geometry()
        bgf = np.stack([sc.render(np.zeros(sc.W), rng, jet=False, apex_cm=0.0) for _ in range(5)])
        truth = sc.triangle(12.0, 32.0)
        fr = sc.render(truth, rng)
        bg = BackgroundModel.from_frames(bgf, geo, sand_frame=fr)
        assert bg.repaired_px > 0
        mid = sc.triangle(9.0, 31.0)
        f2 = sc.render(mid, rng)
        out = measure_frames(np.stack([f2, fr]), geo, bg)
        for k, tr in enumerate((mid, truth)):
            ht = sc.oriented(tr)
            assert np.percentile(np.abs(out["height_cm"][k] - ht), 95) < 0.1, (pol, k)


def test_early_heap_in_background_video_starting_late():
    sc = Scene(polarity=1, container_gap_cm=None)
    rng = np.random.default_rng(5)
    geo = sc.geometry()
    small = sc.triangle(2.0, 30.0)
    bgf = np.stack([sc.render(small, rng, jet=False) for _ in range(5)])  # heap already there
    truth = sc.triangle(12.0, 32.0)
    fr = sc.render(truth, rng)
    bg = BackgroundModel.from_frames(bgf, geo, sand_frame=fr)
    out = measure_frames(fr[None], geo, bg)
    ht = sc.oriented(truth)
    assert np.percentile(np.abs(out["height_cm"][0] - ht), 95) < 0.1
    assert out["area"][0] == pytest.approx(ht.sum() / sc.px_per_cm, rel=0.01)


def test_light_drift_offset_and_gain():
    sc = Scene(polarity=1, gradient=80.0)
    geo, bg, fr, ht = _setup(sc)
    rng = np.random.default_rng(7)
    truth = sc.triangle(12.0, 32.0)
    f2 = sc.render(truth, rng, gain=1.15, drift=8.0)
    g, o = bg.drift_roi(geo.orient(f2))
    assert g == pytest.approx(1.15, abs=0.05)
    out = measure_frames(f2[None], geo, bg)
    assert np.median(np.abs(out["height_cm"][0] - ht)) < 0.03


def test_unresolved_polarity_and_empty_frames():
    sc = Scene(polarity=1)
    rng = np.random.default_rng(1)
    geo = sc.geometry()
    bgf = np.stack([sc.render(np.zeros(sc.W), rng, jet=False, apex_cm=0.0) for _ in range(5)])
    bg = BackgroundModel.from_frames(bgf, geo)
    assert bg.polarity == 0 and not bg.resolved
    empty = measure_frames(bgf, geo, bg)  # nothing to resolve it: no sand
    assert np.all(empty["area"] == 0) and np.all(empty["X"] == 0)
    fr = sc.render(sc.triangle(12.0, 32.0), rng)
    out = measure_frames(np.stack([bgf[0], fr]), geo, bg)  # resolved from the last frame
    assert out["area"][0] == 0
    assert out["X"][1] == pytest.approx(12.0, abs=0.15)


def test_background_is_picklable_and_single_frame_api():
    sc = Scene(polarity=-1, bg_level=190.0)
    geo, bg, fr, ht = _setup(sc)
    bg2 = pickle.loads(pickle.dumps(bg))
    assert bg2.polarity == bg.polarity and np.array_equal(bg2.ref, bg.ref)
    h = surface_height_px(geo.orient(fr), bg2, MeasureParams())
    assert h.shape == ht.shape
    assert np.median(np.abs(h / sc.px_per_cm - ht)) < 0.02


def test_measure_frames_outputs_and_iterables():
    sc = Scene(polarity=1)
    geo, bg, fr, ht = _setup(sc)
    rng = np.random.default_rng(3)
    frames = [sc.render(sc.triangle(X, 32.0), rng) for X in (4.0, 8.0, 12.0)]
    a = measure_frames(np.stack(frames), geo, bg)
    b = measure_frames(iter(frames), geo, bg)
    ro = np.stack(frames)
    ro.flags.writeable = False  # as from np.load(mmap_mode="r") or a Zarr read
    c = measure_frames(ro, geo, bg)
    for k in ("height_cm", "area", "X", "theta", "apex", "wall_line"):
        assert np.array_equal(a[k], b[k], equal_nan=True)
        assert np.array_equal(a[k], c[k], equal_nan=True)
    n, ny, nx = 3, sc.floor_row_px, 280
    assert a["height_cm"].shape == (n, nx) and a["height_cm"].dtype == np.float32
    assert a["wall_line"].shape == (n, ny) and a["wall_line"].dtype == np.uint8
    for k in ("area", "X", "theta", "apex"):
        assert a[k].shape == (n,)
    assert np.allclose(a["X"], [4.0, 8.0, 12.0], atol=0.12)
    assert np.all(np.diff(a["area"]) > 0)
    z = measure_frames(np.zeros((0, sc.H, sc.W), np.uint8), geo, bg)
    assert z["height_cm"].shape == (0, nx)
