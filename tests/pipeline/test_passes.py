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
    # coarse-to-fine starts from seek points up to ~1 s apart (the window is verified
    # afterwards); sparser ones: all frames decoded, every k-th measured
    cp = passes.coarse_plan(info(300, key_every=30), DecodeStep(coarse_stride=10))
    assert cp.keyframes_only and list(cp.indices[:2]) == [0, 30]
    cp = passes.coarse_plan(info(600, key_every=60), DecodeStep(coarse_stride=10))
    assert not cp.keyframes_only and list(cp.indices[:2]) == [0, 10]


def test_streaming_inter_coded_needs_only_the_head_of_the_seek_points():
    inter = info(300, key_every=30)
    cp = passes.coarse_plan(inter, DecodeStep(), streaming=True)
    assert cp.head and cp.keyframes_only and list(cp.indices[:2]) == [0, 30]
    # no t0 skip: nothing to find before the full-rate pass, which stops itself
    assert passes.coarse_plan(inter, DecodeStep(skip_before_t0=False), streaming=True) is None
    assert passes.coarse_plan(info(3000, key_every=300), DecodeStep(), streaming=True) is None
    # all-intra video and coarse-to-fine keep their coarse pass
    assert not passes.coarse_plan(info(300), DecodeStep(), streaming=True).head
    assert not passes.coarse_plan(inter, DecodeStep(coarse_stride=10), streaming=True).head


def test_open_end_rule_in_measured_frames():
    rule = passes.open_end_rule(info(300), DecodeStep(), 28.0)
    assert rule.x_min_cm == 28.0 - passes.OPEN_MARGIN_CM
    assert rule.persist == 30 and rule.after == 15  # 1 s of frames at the end, then 0.5 s
    assert passes.open_end_rule(info(300), DecodeStep(stride=3), 28.0).persist == 10


def test_fine_span_from_before_first_sand_to_after_open_end():
    vi = info(300)
    idx = np.arange(0, 300, 30)
    X = [0, 0, 0, 2, 5, 9, 14, 27.95, 28.0, 28.0]
    fine, stop = passes.fine_indices(vi, DecodeStep(), coarse(idx, X), 28.0, None, None)
    assert fine[0] <= 60 - 1 and fine[0] >= 30  # from the last empty sample, minus a margin
    assert stop == min(300, 240 + 15) and fine[-1] == stop - 1
    # a plateau a few mm short of the lip (the staircase's last step) is not the open end
    _, stop = passes.fine_indices(vi, DecodeStep(), coarse(idx, X[:7] + [27.8, 27.8, 27.8]), 28.0, None, None)
    assert stop == 300


def test_fine_no_sand_seen_means_every_frame():
    fine, stop = passes.fine_indices(info(300), DecodeStep(), coarse(np.arange(0, 300, 30), [0] * 10), 28.0, None, None)
    assert fine.size == 300 and stop == 300


def test_coarse_to_fine_window_reaches_back_before_the_transition():
    vi = info(900)
    idx = np.arange(0, 900, 10)
    X = np.r_[np.zeros(3), np.linspace(0.5, 20, idx.size - 3)]
    d = DecodeStep(coarse_stride=10, fine_window_s=1.0)
    fine, _ = passes.fine_indices(vi, d, coarse(idx, X), 28.0, transition_video_s=20.0, t0_video_s=1.0)
    t = fine / 30.0
    back = 1.0 + passes.BACK_SPACINGS * 10 / 30.0
    assert np.all(np.diff(fine) == 1)  # one full-rate window, nothing around t0 (the area fit gives t0)
    assert np.isclose(t.min(), 20.0 - back, atol=0.05) and np.isclose(t.max(), 21.0, atol=0.05)
    assert fine.size < 0.2 * 900


def _widen(measured, t_c, attempt=0, n=3000, start=30, stop=3000):
    return passes.widen_transition_window(info(n), DecodeStep(coarse_stride=10, fine_window_s=1.5), np.asarray(measured),
                                          t_c, start=start, stop=stop, spacing_s=1.0, attempt=attempt)


def test_transition_inside_full_rate_frames_is_accepted():
    measured = np.r_[np.arange(0, 3000, 30), np.arange(1200, 1500)]  # coarse + full rate 40-50 s
    assert _widen(measured, 45.0).size == 0
    assert _widen(measured, None).size == 0


def test_transition_at_the_window_edge_widens_back_twice_as_far_each_time():
    measured = np.r_[np.arange(0, 3000, 30), np.arange(1200, 1500)]
    margin = 3.0  # max(2 x 1.5 s, 3 coarse spacings of 1 s)
    extra = _widen(measured, 40.1)  # right at the start of the full-rate run
    t = extra / 30.0
    assert np.isclose(t.min(), 40.1 - 2 * margin, atol=0.05) and t.max() < 40.0
    assert not np.isin(extra, measured).any()
    extra2 = _widen(measured, 40.1, attempt=1)
    assert np.isclose(extra2.min() / 30.0, 40.1 - 4 * margin, atol=0.05)


def test_transition_in_coarse_only_frames_gets_a_window_and_never_before_start():
    measured = np.r_[np.arange(0, 3000, 30), np.arange(1200, 1500)]
    extra = _widen(measured, 10.0, attempt=3)
    assert extra.min() == 31 and extra.max() / 30.0 <= 11.5 + 1e-9  # from start (frame 30 is measured) to fine_window_s past it
    # a window that cannot grow further (it starts at `start`) is accepted
    measured = np.r_[measured, np.arange(30, 400)]
    assert _widen(measured, 10.0).size == 0


def test_transition_too_close_to_the_end_of_the_window_extends_forward():
    measured = np.r_[np.arange(0, 3000, 30), np.arange(1200, 1500)]
    extra = _widen(measured, 49.5)
    assert extra.size and extra.min() >= 1500 and np.isclose(extra.max() / 30.0, 51.0, atol=0.05)


def test_coarse_to_fine_without_a_transition_looks_at_the_late_part_at_full_rate():
    vi = info(300)
    idx = np.arange(0, 300, 10)
    fine, stop = passes.fine_indices(vi, DecodeStep(coarse_stride=10), coarse(idx, np.linspace(0, 5, idx.size)),
                                     28.0, transition_video_s=None, t0_video_s=0.5)
    start = 20 - int(round(0.25 * 30))  # the last coarse sample without sand (X 0.34 cm, area < 0.05), minus 0.25 s
    assert np.all(np.diff(fine) == 1) and fine[-1] == stop - 1 == 299
    assert abs(fine.size - passes.LATE_FRAC * (stop - start)) <= 1


def test_slope_drop_onset_finds_the_first_avalanche_drop_and_ignores_smooth_drift():
    rng = np.random.default_rng(0)
    t = np.arange(0.0, 60.0, 1.0)
    theta = 32.0 + 0.05 * t + rng.normal(0, 0.03, t.size)  # continuous: smooth drift
    assert passes.slope_drop_onset(t, theta) is None
    saw = theta.copy()
    for k in range(30, 60, 3):  # staircase from t = 30 s: a 1.5 deg drop every 3 s
        saw[k:] -= 1.5
        saw[k:k + 3] += np.linspace(0, 1.4, 3)
    onset = passes.slope_drop_onset(t, saw)
    assert onset is not None and 27.0 <= onset <= 30.0
    assert passes.slope_drop_onset(t[:5], saw[:5]) is None  # too few samples
