"""Which frames the skip strategies decode (pure planning)."""

from __future__ import annotations

import numpy as np

from heaparchive.inputs.video import VideoInfo
from heaparchive.pipeline import passes
from heaparchive.pipeline.spec import DecodeStep


def info(n=300, fps=30.0, key_every=1):
    k = np.zeros(n, bool)
    k[::key_every] = True
    return VideoInfo("file", n, 64, 48, fps, "container", "x", np.arange(n) / fps, np.arange(n), k)


def coarse(idx, X):
    X = np.asarray(X, float)
    return {"index": np.asarray(idx), "X": X, "area": X ** 2 * 0.33}


def test_no_skips_no_coarse_pass():
    d = DecodeStep(skip_before_t0=False, stop_at_open_end=False, coarse_stride=0)
    assert passes.coarse_plan(info(), d) is None


def test_intra_coarse_pass_one_frame_a_second_and_the_last():
    cp = passes.coarse_plan(info(300), DecodeStep())
    assert not cp.keyframes_only
    assert list(cp.indices[:3]) == [0, 30, 60] and cp.indices[-1] == 299


def test_inter_uses_seek_points_or_gives_up():
    cp = passes.coarse_plan(info(300, key_every=30), DecodeStep())
    assert cp.keyframes_only and list(cp.indices[:2]) == [0, 30]
    assert passes.coarse_plan(info(3000, key_every=300), DecodeStep()) is None  # 10 s GOP
    # coarse-to-fine needs a plateau-resolving pass: all frames decoded, every k-th measured
    cp = passes.coarse_plan(info(300, key_every=30), DecodeStep(coarse_stride=10))
    assert not cp.keyframes_only and list(cp.indices[:2]) == [0, 10]


def test_fine_span_from_before_first_sand_to_after_open_end():
    vi = info(300)
    idx = np.arange(0, 300, 30)
    X = [0, 0, 0, 2, 5, 9, 14, 27.8, 27.9, 27.9]
    fine, stop = passes.fine_indices(vi, DecodeStep(), coarse(idx, X), 28.0, None, None)
    assert fine[0] <= 60 - 1 and fine[0] >= 30  # from the last empty sample, minus a margin
    assert stop == min(300, 240 + 15) and fine[-1] == stop - 1


def test_fine_no_sand_seen_means_every_frame():
    fine, stop = passes.fine_indices(info(300), DecodeStep(), coarse(np.arange(0, 300, 30), [0] * 10), 28.0, None, None)
    assert fine.size == 300 and stop == 300


def test_coarse_to_fine_windows_cover_t0_and_reach_back_before_the_transition():
    vi = info(900)
    idx = np.arange(0, 900, 10)
    X = np.r_[np.zeros(3), np.linspace(0.5, 20, idx.size - 3)]
    d = DecodeStep(coarse_stride=10, fine_window_s=1.0)
    fine, _ = passes.fine_indices(vi, d, coarse(idx, X), 28.0, transition_video_s=20.0, t0_video_s=1.0)
    t = fine / 30.0
    assert t.min() <= 20 / 30.0 and np.any(np.isclose(t, 2.0))  # from the last empty coarse sample, around t0
    back = max(1.0, passes.BACK_FRAC * 19.0)
    assert np.isclose(t[t > 3].min(), 20.0 - back, atol=0.05) and np.isclose(t.max(), 21.0, atol=0.05)
    assert fine.size < 0.4 * 900


def test_coarse_to_fine_without_a_transition_looks_at_everything():
    vi = info(300)
    idx = np.arange(0, 300, 10)
    fine, _ = passes.fine_indices(vi, DecodeStep(coarse_stride=10), coarse(idx, np.linspace(0, 5, idx.size)),
                                  28.0, transition_video_s=None, t0_video_s=0.5)
    assert fine.size >= 300 - 20 and np.all(np.diff(fine) == 1)  # every frame after the first sand
