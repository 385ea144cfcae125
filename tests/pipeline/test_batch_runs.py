"""Several runs with several workers: computed side by side, one core each, committed one at a time, with
the products and reports one run at a time gives, a failure named without stopping the others."""

from __future__ import annotations

import numpy as np
import pytest

from heaparchive.archive.repo import Archive
from heaparchive.inputs.video import probe
from heaparchive.operations.ingest import ingest
from heaparchive.pipeline.execution import plan_execution
from heaparchive.archive import layout
from heaparchive.pipeline.process import RunPlan, batch_order, process, runs_at_once
from heaparchive.pipeline.spec import load_spec
from heap_scenes import SceneCache, products


@pytest.fixture(scope="module")
def scenes(tmp_path_factory):
    return SceneCache(tmp_path_factory.mktemp("batch-scenes"))


def _archive(path, scenes, seeds):
    ids = []
    for seed, kw in seeds:
        res = scenes.get(seed, **kw)
        ids.append(ingest(path, res.video, res.meta, res.rig_log).run_id)
    return ids


def _rp(measure: bool) -> RunPlan:
    return RunPlan("r", measure, True, "m", "a")


def test_runs_at_once_only_with_local_workers_and_runs_to_decode():
    two = [_rp(True), _rp(True), _rp(False)]
    assert runs_at_once(2, None, two) == 2
    assert runs_at_once(4, None, two) == 2  # no more than the runs to decode
    assert runs_at_once(1, None, two) == 1
    assert runs_at_once(2, "threads", two) == 1  # an explicit scheduler: its own tasks
    assert runs_at_once(2, None, [_rp(True), _rp(False)]) == 1


def test_a_batch_starts_the_most_decoding_first():
    plans = [RunPlan("mpeg4-9000", True, True, "m", "a", pixels=9000 * 640 * 480),
             RunPlan("current", False, True, "m", "a", pixels=10**12),
             RunPlan("ffv1-1278", True, True, "m", "a", pixels=1278 * 640 * 480),
             RunPlan("mjpeg-915", True, True, "m", "a", pixels=915 * 640 * 480),
             RunPlan("same-bytes-more-pixels", True, True, "m", "a", pixels=2000 * 640 * 480)]
    sizes = {"mpeg4-9000": 57 * 10**6, "ffv1-1278": 224 * 10**6, "mjpeg-915": 15 * 10**6,
             "same-bytes-more-pixels": 15 * 10**6}
    order = [plans[i].run_id for i in batch_order(plans, sizes)]
    assert order == ["ffv1-1278", "mpeg4-9000", "same-bytes-more-pixels", "mjpeg-915", "current"]
    # sizes unknown (0): the pixels decide, as before
    assert [plans[i].run_id for i in batch_order(plans, {})][:2] == ["mpeg4-9000", "same-bytes-more-pixels"]


@pytest.mark.parametrize("codec", ["mjpeg", "png"])
def test_video_bytes_is_the_stored_file_or_frame_folder(tmp_path, scenes, codec):
    res = scenes.get(1, codec=codec, duration_s=3.0)
    rid = _archive(tmp_path / "a", scenes, [(1, {"codec": codec, "duration_s": 3.0})])[0]
    g = layout.run_group(Archive.open(tmp_path / "a").read().root, rid)
    files = [res.video] if res.video.is_file() else [p for p in res.video.iterdir() if p.is_file()]
    assert res.video.is_dir() == (codec == "png")
    assert layout.video_bytes(g) == sum(p.stat().st_size for p in files) > 0


def test_a_shared_run_decodes_on_one_core(scenes):
    res = scenes.get(1)
    info = probe(res.video)
    spec = load_spec("standard")
    own = plan_execution(info, spec, workers=1)
    shared = plan_execution(info, spec, workers=1, shared=True)
    assert own.decoder.decoders == 2 or own.tune  # alone: two decoders on all-intra video, or the trials
    assert shared.one_worker and shared.decoder.threads == 1 and shared.decoder.decoders == 1
    assert not shared.decoder.decode_ahead  # decoded and measured in the run's own thread: the other run has the other core
    assert not shared.tune and shared.prefetch_threads == 1


def test_a_batch_gives_the_products_and_reports_of_one_run_at_a_time(tmp_path, scenes):
    seeds = [(1, {}), (2, {"duration_s": 12.0}), (3, {"codec": "mpeg4"})]
    spec = load_spec("standard")
    one, two = tmp_path / "one", tmp_path / "two"
    ids = _archive(one, scenes, seeds)
    assert _archive(two, scenes, seeds) == ids
    rep1 = process(one, None, spec, workers=1)
    rep2 = process(two, None, spec, workers=2)
    assert [r.run_id for r in rep2] == [r.run_id for r in rep1]
    assert all(r.status == "processed" for r in rep1 + rep2)
    for rid in ids:
        a, b = products(one, rid), products(two, rid)
        assert a.keys() == b.keys()
        for k in a:
            np.testing.assert_array_equal(a[k], b[k], err_msg=f"{rid} {k}")
    assert len(Archive.open(two).history()) == len(Archive.open(one).history())  # one commit per run


def test_a_failed_run_in_a_batch_is_named_and_the_others_land(tmp_path, scenes, monkeypatch):
    import heaparchive.pipeline.process as proc

    ids = _archive(tmp_path / "a", scenes, [(1, {}), (4, {}), (5, {})])
    real = proc.compute_run

    def failing(arch, run_id, *a, **kw):
        if run_id == ids[1]:
            raise proc.HeapArchiveError("video: broken on purpose")
        return real(arch, run_id, *a, **kw)

    monkeypatch.setattr(proc, "compute_run", failing)
    reps = process(tmp_path / "a", None, load_spec("quick"), workers=2)
    assert [r.run_id for r in reps] == ids
    assert [r.status for r in reps] == ["processed", "failed", "processed"]
    assert reps[1].error == "video: broken on purpose"
    assert "series/X" in products(tmp_path / "a", ids[2]) and not products(tmp_path / "a", ids[1])


def test_a_batch_without_keep_going_starts_no_run_after_a_failure(tmp_path, scenes, monkeypatch):
    import heaparchive.pipeline.process as proc

    ids = _archive(tmp_path / "b", scenes, [(1, {}), (4, {}), (5, {}), (6, {})])
    started: list[str] = []
    real = proc.compute_run

    def failing(arch, run_id, *a, **kw):
        started.append(run_id)
        if len(started) == 1:
            raise RuntimeError("broken on purpose")
        return real(arch, run_id, *a, **kw)

    monkeypatch.setattr(proc, "compute_run", failing)
    with pytest.raises(RuntimeError, match="broken on purpose"):
        process(tmp_path / "b", None, load_spec("quick"), workers=2, keep_going=False)
    assert len(started) < len(ids)  # the runs not yet started were cancelled
