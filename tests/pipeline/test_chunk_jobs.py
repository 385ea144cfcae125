"""How a pass is split into tasks, and the one-worker decoder thread trials."""

from __future__ import annotations

import numpy as np
import pytest

from heaparchive.inputs.video import VideoInfo
from heaparchive.pipeline import decoder_tuning as dt
from heaparchive.pipeline import tasks as fr


def info(n: int, key_every: int | None = None) -> VideoInfo:
    key = np.ones(n, bool) if key_every is None else (np.arange(n) % key_every == 0)
    t = np.arange(n) / 30.0
    return VideoInfo("file", n, 64, 48, 30.0, "stream", "mpeg4", t, np.arange(n), key)


def split(vi, idx, chunk, **kw):
    return fr.chunk_jobs("v.avi", vi, None, idx, chunk_frames=chunk, **kw)


def covers(jobs, idx):
    got = np.concatenate([j.indices for j in jobs])
    np.testing.assert_array_equal(got, idx)


def test_intra_tasks_are_cut_by_count_and_at_gaps():
    idx = np.r_[np.arange(0, 250), np.arange(600, 700)]
    jobs = split(info(1000), idx, 100)
    covers(jobs, idx)
    assert [j.n_out for j in jobs] == [100, 100, 50, 100]


@pytest.mark.parametrize("start", [0, 7, 33])
def test_inter_coded_tasks_start_at_seek_points_when_one_is_close(start):
    vi = info(2000, key_every=30)
    idx = np.arange(start, 2000)
    jobs = split(vi, idx, 256)
    covers(jobs, idx)
    for j in jobs[1:]:
        assert vi.keyframe[j.indices[0]]  # a seek point within 64 frames of every cut
    assert all(256 <= j.n_out <= 256 + 64 for j in jobs[:-1])


def test_sparse_seek_points_leave_the_cut_where_it_was():
    vi = info(2000, key_every=540)
    jobs = split(vi, np.arange(2000), 256)
    # no seek point within 64 frames after 256: cut there; 540 is within 64 after 512: moved there
    assert [j.n_out for j in jobs[:3]] == [256, 284, 256]
    covers(jobs, np.arange(2000))


def test_trial_tasks_come_first_and_alternate():
    tuner = dt.DecoderTuner((0, 1))
    jobs = split(info(3000, key_every=30), np.arange(3000), 1024, decoder=fr.DecoderSettings(tuner=tuner))
    covers(jobs, np.arange(3000))
    trials = [j.decoder.trial for j in jobs]
    assert trials[:4] == [0, 1, 2, 3] and all(t is None for t in trials[4:])
    assert all(dt.TRIAL_FRAMES <= j.n_out <= dt.TRIAL_FRAMES + 32 for j in jobs[:4])
    assert [tuner.threads(t) for t in range(4)] == [0, 1, 1, 0]


def test_tuner_picks_the_faster_option_only_after_every_trial():
    t = dt.DecoderTuner((0, 1))
    t.record(0, 100, 1.0)
    t.record(1, 100, 0.5)
    t.record(2, 100, 0.5)
    assert t.threads(None) == 0  # a trial is still out: the default
    t.record(3, 100, 1.0)
    assert t.threads(None) == 1
    rep = t.report()
    assert rep["decoder_threads_0_ms_per_frame"] == pytest.approx(10.0)
    assert rep["decoder_threads_1_ms_per_frame"] == pytest.approx(5.0)
    slow_single = dt.DecoderTuner((0, 1))
    for k, s in enumerate((0.4, 0.9, 0.9, 0.4)):
        slow_single.record(k, 100, s)
    assert slow_single.threads(None) == 0

