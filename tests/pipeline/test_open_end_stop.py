"""The full-rate pass stops itself at the open end (inter-coded video, no keyframe pass).

The stop rule is checked per task and shared between the tasks of a pass; the
kept frames are decided on the merged frames, so the products are the same
whatever the task split or the worker count, and match what a pass without
the stop (every frame) measured up to that frame.
"""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest

from heaparchive.archive.repo import Archive  # noqa: E402
from heaparchive.operations.ingest import ingest  # noqa: E402
from heaparchive.pipeline import tasks as fr  # noqa: E402
from heaparchive.pipeline import passes  # noqa: E402
from heaparchive.pipeline.process import compute_run, plan_run  # noqa: E402
from heaparchive.pipeline.spec import load_spec  # noqa: E402
from heap_scenes import make_scene  # noqa: E402


DURATION_S = 24.0  # the open end is reached at ~8 s


@pytest.fixture(scope="module", params=["mpeg4", "h264"])
def open_end_run(tmp_path_factory, request):
    """A continuous fixed run reaching the open end of a short cell at ~8 s, filmed 16 s beyond
    (MPEG-4: a seek point every second; H.264: every 2 s, with B-frames)."""
    d = tmp_path_factory.mktemp("open-end")
    s = make_scene(d / "scene", 41, codec=request.param, mode="fixed", F_cm2_s=6.0, h_cm=6.0, length_cm=12.0,
                   duration_s=DURATION_S, stop_at_open_end=False)
    truth = json.loads(s.truth.read_text())["summary"]
    rid = ingest(d / "arch", s.video, s.meta, s.rig_log).run_id
    return Archive.open(d / "arch"), rid, truth


def _compute(arch, rid, spec, **kw):
    return compute_run(arch, rid, spec, plan_run(arch.read().root, rid, spec, force=True), **kw)


def test_stop_rule_fires_after_a_run_of_frames_at_the_end():
    rule = passes.StopRule(x_min_cm=10.0, area_min_cm2=-np.inf, persist=3, after=5)
    idx = np.arange(100, 110)
    X = np.array([9, 10, 11, 9, 10, 10, 10.5, 12, 12, 12], float)
    assert passes.stop_frame(idx, X, np.zeros(10), rule) == 106 + 5  # the run 104..106
    assert passes.stop_frame(idx[:6], X[:6], np.zeros(6), rule) is None
    # any part of the frames bounds the answer for the whole: the first run of the whole comes no later
    assert passes.stop_frame(idx[5:], X[5:], np.zeros(5), rule) >= passes.stop_frame(idx, X, np.zeros(10), rule)
    sand = passes.sand_rule()
    assert passes.stop_frame(idx[:2], [0.0, 1.0], [0.0, 1.0], sand) == 101


def test_watch_keeps_the_lowest_bound_and_travels_without_its_lock():
    import pickle

    w = fr.StopWatch(passes.sand_rule())
    assert not w.past(10**9)
    w.lower(50)
    w.lower(70)
    assert w.bound == 50 and w.past(51) and not w.past(50)
    copy = pickle.loads(pickle.dumps(w))
    assert copy.bound is None and copy.rule == w.rule


def test_inter_coded_pass_stops_at_the_open_end_and_keeps_the_answer(open_end_run):
    arch, rid, truth = open_end_run
    spec = load_spec("standard")
    m1, _, summary, t1 = _compute(arch, rid, spec, workers=1)
    fps = 15.0
    t_open_video = truth["t0_video_s"] + truth["t_open_s"]
    # the keyframe pass is gone: the coarse pass stopped at the first sand
    assert t1["coarse_frames"] <= 2 * fr.BATCH
    stop = t1["stopped_at_frame"]
    assert stop > 0
    # stopped within ~2 s after the toe reached the open end, never before it
    assert t_open_video * fps < stop < (t_open_video + 2.5) * fps
    # the last ~6 s were not decoded: past the stop, only what the decoder thread reads ahead
    # (up to 4 batches); before the pass, the coarse frames and up to a GOP (2 s) from its seek point
    assert t1["frames_decoded"] <= stop + 4 * fr.BATCH + t1["coarse_frames"] + 2 * fps < (DURATION_S - 6) * fps
    assert m1["t_video_s"][-1] <= (stop + 0.5) / fps
    assert summary["regime"] == truth["regime"] == "continuous"
    assert summary["t_open_s"] == pytest.approx(truth["t_open_s"], abs=0.3)
    assert summary["F_in_cm2_s"] == pytest.approx(truth["F_in_cm2_s"], rel=0.03)
    # two workers and other task sizes: the same frames and products
    small = replace(spec, decode=replace(spec.decode, chunk_frames=40))
    for kw, sp in (({"workers": 2}, spec), ({"workers": 2}, small), ({"workers": 1, "scheduler": "threads"}, small)):
        m2, _, s2, t2 = _compute(arch, rid, sp, **kw)
        assert t2["stopped_at_frame"] == stop, kw
        # the tasks start in frame order, so those past the stop are skipped
        assert t2["frames_decoded"] < (DURATION_S - 6) * fps, kw
        for k in ("t_video_s", "X", "area", "theta", "surface", "wall_line"):
            np.testing.assert_array_equal(np.asarray(m2[k]), np.asarray(m1[k]), err_msg=f"{k} {kw}")
        assert s2 == summary
    # without the stop: every frame; up to the stop frame the same measurements
    full_spec = replace(spec, decode=replace(spec.decode, stop_at_open_end=False))
    mf, _, _, tf = _compute(arch, rid, full_spec, workers=1)
    assert "stopped_at_frame" not in tf and mf["t_video_s"].size > m1["t_video_s"].size
    k = np.searchsorted(mf["t_video_s"], m1["t_video_s"])
    np.testing.assert_array_equal(mf["t_video_s"][k], m1["t_video_s"])
    np.testing.assert_array_equal(np.asarray(mf["surface"])[k], np.asarray(m1["surface"]))


def test_spilled_products_are_cut_at_the_stop(open_end_run, tmp_path):
    arch, rid, _ = open_end_run
    spec = load_spec("standard")
    mem, _, _, t = _compute(arch, rid, spec, workers=2)
    disk, _, _, _ = _compute(arch, rid, spec, workers=2, spill_dir=tmp_path)
    for k in ("surface", "wall_line"):
        assert len(disk[k]) == mem["t_video_s"].size
        np.testing.assert_array_equal(np.asarray(disk[k]), np.asarray(mem[k]))


def test_one_worker_runs_the_pass_as_one_task_and_tells_its_progress(open_end_run, monkeypatch):
    arch, rid, _ = open_end_run
    spec = load_spec("standard")
    jobs = []
    run_chunk = fr.run_chunk

    def spy(job, ahead=None, on_frames=None):
        jobs.append(job)
        return run_chunk(job, ahead, on_frames)

    from heaparchive.pipeline import schedule

    monkeypatch.setattr(schedule, "run_chunk", spy)
    ticks: list[tuple[int, int]] = []
    _compute(arch, rid, spec, workers=1, progress=lambda done, total: ticks.append((done, total)))
    # the full-rate pass (the coarse pass, decoded during the setup, is run directly); the scene is shorter
    # than the former 1024-frame tasks, so it is the progress below that tells progress within a task
    assert len(jobs) == 1
    total = jobs[0].n_out
    done = [d for d, _ in ticks]
    assert {t for _, t in ticks} == {total} and done == sorted(done) and done[-1] == total
    # within the task, after each batch, up to where it stopped at the open end
    assert len(done) >= 10 and done[0] == fr.BATCH
