"""The tracked coarse search (`_tracked`) gives the full search's heights bit
for bit, whatever its guess: on hand-made heaps of either polarity and wall
side and every coarse factor, on a heap that grows, on avalanches that drop the
surface below the guess, on holes inside the heap (the lost track the
certificate must catch), and on random guesses; and it reads less."""

from __future__ import annotations

import numpy as np
import pytest

from heaparchive.measure import BackgroundModel, MeasureParams
from heaparchive.measure import _tracked
from heaparchive.measure.surface import SearchState, _raw_batch, _raw_batch_full, make_plan

from scenes import Scene


def _setup(sc: Scene, params: MeasureParams):
    rng = np.random.default_rng(sc.seed)
    geo = sc.geometry()
    bgf = np.stack([sc.render(np.zeros(sc.W), rng, jet=False) for _ in range(3)])
    bg = BackgroundModel.from_frames(bgf, geo, sand_frame=sc.render(sc.triangle(14.0, 32.0), rng))
    return rng, geo, bg, make_plan(bg, params)


def _heaps(sc: Scene, rng, n: int = 12) -> list[np.ndarray]:
    """A growing heap, then an avalanche that drops it, then a hole inside it."""
    geo = sc.geometry()
    frames = []
    for k in range(n):
        X = 4.0 + 1.2 * k if k < n - 4 else 4.0 + 1.2 * (n - 5) - 2.5 * (k - n + 5)
        frames.append(sc.render(sc.triangle(X, 33.0 if k < n - 4 else 28.0), rng))
    hole = frames[-1].copy()
    r_floor = sc.floor_row_px
    cols = slice(geo.wall_col_px + 20, geo.wall_col_px + 60) if sc.closed_wall == "left" else \
        slice(geo.wall_col_px - 60, geo.wall_col_px - 20)
    hole[r_floor - 14:r_floor - 6, cols] = int(np.median(frames[0][:20, cols]))  # background inside the heap
    frames.append(hole)
    return frames


def _rois(frames, geo):
    return [geo.orient(f) for f in frames]


@pytest.mark.parametrize("ppc,closed,polarity", [(10.0, "left", 1), (10.0, "right", -1), (24.0, "left", -1),
                                                 (36.0, "right", 1), (5.0, "left", 1)])
def test_tracked_heights_equal_the_full_search(ppc, closed, polarity):
    W = 320 if ppc <= 10 else 640
    wall = 12 if closed == "left" else W - 12
    sc = Scene(W=W, H=240 if ppc <= 10 else 480, floor_row_px=220 if ppc <= 10 else 440, px_per_cm=ppc, closed_wall=closed, wall_col_px=wall, polarity=polarity,
               length_cm=(W - 24) / ppc, seed=int(ppc))
    params = MeasureParams()
    rng, geo, bg, plan = _setup(sc, params)
    rois = _rois(_heaps(sc, rng), geo)
    full = _raw_batch_full(rois, bg, params, plan)
    tracked = _raw_batch(rois, bg, params, plan)
    assert full[-1].max() > 5  # a heap was measured
    assert np.array_equal(tracked, full)


@pytest.mark.parametrize("blur3", [False, True])
def test_any_previous_line_gives_the_same_heights(blur3):
    """Random lines (far above, below, in the jet, none): the search builds what it reads, or all."""
    sc = Scene(px_per_cm=10.0 if blur3 else 36.0, W=640, H=480, floor_row_px=440, length_cm=16.0, seed=3)
    params = MeasureParams()
    rng, geo, bg, plan = _setup(sc, params)
    assert plan.blur3 is blur3
    rois = _rois(_heaps(sc, rng), geo)
    ref = _raw_batch_full(rois, bg, params, plan)
    state = SearchState()
    for i, roi in enumerate(rois):
        for trial in range(4):
            state.ready(plan)
            state.line[:] = rng.integers(-3, plan.nyc + 4, plan.nxc)
            got = _raw_batch([roi], bg, params, plan, state)
            assert np.array_equal(got[0], ref[i]), (i, trial)
    assert state.frames == 4 * len(rois)


def _one(roi, plan, line):
    """(built in full, cells built, coarse heights) of one frame after `line`."""
    state = SearchState()
    state.ready(plan)
    state.line[:] = line
    state.small[:] = np.nan  # a cell left unbuilt stays NaN
    full = _tracked.tracked_frame(roi, False, plan.row_off, plan.factor, plan.blur3, plan.thr_c, plan.d_rows,
                                  plan.d_cols, plan.d_ref, 0, plan.noise, plan.pol, plan.gap_rows,
                                  plan.floor_tol_rows, plan.coarse_col, plan.thr_sum, plan.vs, plan.half,
                                  max(1, plan.gap_rows), state.small, state.tmp, state.line, state.cols, state.bcols,
                                  state.hc, -1, state.no_wall[0], np.empty(plan.nx, np.float32))
    return full, int(np.count_nonzero(np.isfinite(state.small))), state.hc.copy()


def test_the_recent_surface_saves_most_cells_and_a_rise_falls_back_to_the_full_frame():
    sc = Scene(px_per_cm=36.0, W=640, H=480, floor_row_px=440, length_cm=16.0, seed=5, container_gap_cm=None)
    params = MeasureParams()
    rng, geo, bg, plan = _setup(sc, params)
    frames = _heaps(sc, rng)
    roi = np.ascontiguousarray(geo.orient(frames[7]))
    full_cold, n_cold, truth = _one(roi, plan, -1)
    assert n_cold == plan.nyc * plan.nxc  # no line: everything
    full_warm, n_warm, hc = _one(roi, plan, truth)
    assert np.array_equal(hc, truth) and full_warm == 0
    assert n_warm < 0.6 * n_cold
    # a line far below (the heap grew a lot since): built in full, the heights the same
    full_low, _, hc_low = _one(roi, plan, truth // 3)
    assert np.array_equal(hc_low, truth) and full_low == 1


@pytest.mark.parametrize("closed", ["left", "right"])
def test_the_wall_line_is_copied_on_the_way(closed):
    W = 320
    sc = Scene(W=W, closed_wall=closed, wall_col_px=12 if closed == "left" else W - 12, length_cm=(W - 24) / 10.0)
    params = MeasureParams()
    rng, geo, bg, plan = _setup(sc, params)
    rois = _rois(_heaps(sc, rng, n=6), geo)
    wl = np.empty((len(rois), plan.ny), np.uint8)
    _raw_batch(rois, bg, params, plan, wall_col=5, wall_out=wl)
    np.testing.assert_array_equal(wl, np.stack([r[:, 5] for r in rois]))
