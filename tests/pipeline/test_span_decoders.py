"""One worker on inter-coded video: two decoders on alternate spans from seek points give the frames,
in order, and the products of one decoder."""

from __future__ import annotations

import numpy as np
import pytest

from heaparchive.archive.repo import Archive
from heaparchive.operations.ingest import ingest
from heaparchive.inputs.video import probe, read_frames, read_spans
from heaparchive.pipeline import decode_ahead
from heaparchive.pipeline.decode_ahead import DecodeAhead, keyframe_spans
from heaparchive.pipeline.spec import load_spec
from heap_scenes import compute_with_decoders, make_scene


@pytest.fixture(scope="module")
def mpeg4_run(tmp_path_factory):
    d = tmp_path_factory.mktemp("spans")
    s = make_scene(d / "scene", 62, codec="mpeg4", mode="fixed", F_cm2_s=3.0, h_cm=3.0)
    rid = ingest(d / "arch", s.video, s.meta, s.rig_log).run_id
    return s, Archive.open(d / "arch"), rid


def test_keyframe_spans_start_at_seek_points_and_cover_every_frame():
    key = np.zeros(100, bool)
    key[::10] = True
    idx = np.arange(3, 97)
    spans = keyframe_spans(idx, key, 25)
    assert np.array_equal(np.concatenate(spans), idx)
    assert all(key[w[0]] for w in spans[1:]) and all(w.size >= 25 for w in spans[:-1])


def test_read_spans_gives_the_frames_of_read_frames(mpeg4_run):
    s, _, _ = mpeg4_run
    info = probe(s.video)
    idx = np.arange(5, info.n_frames - 3)
    spans = keyframe_spans(idx, info.keyframe, 40)
    assert len(spans) >= 3
    ref = list(read_frames(s.video, info, indices=idx))
    got = list(read_spans(s.video, info, spans))
    assert [i for i, _ in got] == [i for i, _ in ref]
    assert all(np.array_equal(a, b) for (_, a), (_, b) in zip(got, ref))


def test_span_threads_give_the_frames_in_order_even_when_one_is_missing(mpeg4_run):
    s, _, _ = mpeg4_run
    info = probe(s.video)
    spans = keyframe_spans(np.arange(info.n_frames), info.keyframe, 40)
    dropped = int(spans[1][7])

    def reader(mine, stats):
        for i, f in read_spans(s.video, info, mine, stats=stats):
            if i != dropped:  # a decoder that loses a frame: the spans must not shift
                yield i, f

    got = [i for i, _ in DecodeAhead.spans(reader, spans, 2, group=16)]
    assert got == [i for i in range(info.n_frames) if i != dropped]


@pytest.mark.parametrize("pipeline", ["standard", "quick"])
def test_two_span_decoders_give_the_same_products(mpeg4_run, monkeypatch, pipeline):
    _, arch, rid = mpeg4_run
    monkeypatch.setattr(decode_ahead, "SPAN_BYTES", 2 * 2**20)  # short spans, so this short video is split
    spec = load_spec(pipeline)
    out = {}
    for n in (1, 2):
        out[n], seen = compute_with_decoders(arch, rid, spec, monkeypatch, n)
        assert seen and n in seen
    (m1, s1, sum1, _), (m2, s2, sum2, _) = out[1], out[2]
    assert sum1 == sum2
    for k in m1:
        np.testing.assert_array_equal(np.asarray(m1[k]), np.asarray(m2[k]), err_msg=k)
    for k in s1:
        if not k.startswith("_"):
            np.testing.assert_array_equal(s1[k], s2[k], err_msg=k)
