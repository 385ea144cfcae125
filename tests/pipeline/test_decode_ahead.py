"""DecodeAhead: frames come in order, errors reach the consumer, close stops the helper threads;
with several decoders (all-intra video) each frame is decoded once, by one of them."""

import threading

import numpy as np
import pytest

from heaparchive.pipeline.decode_ahead import DecodeAhead


def _frames(n, fail_at=None):
    for i in range(n):
        if i == fail_at:
            raise OSError("decoder: corrupt packet")
        yield i, np.full((2, 2), i, np.uint8)


def test_frames_in_order_and_the_thread_ends():
    a = DecodeAhead(_frames(200), {}, depth=8)  # more frames than the queue holds
    assert [i for i, _ in a] == list(range(200))
    assert not any(t.is_alive() for t in a._threads)


def test_an_error_in_the_decoder_reaches_the_consumer():
    with pytest.raises(OSError, match="corrupt packet"):
        for _ in DecodeAhead(_frames(50, fail_at=20), {}, depth=4):
            pass


def test_close_without_reading_stops_a_blocked_producer():
    before = threading.active_count()
    a = DecodeAhead(_frames(10_000), {}, depth=4)  # the producer blocks on the full queue
    a.close()
    assert not any(t.is_alive() for t in a._threads) and threading.active_count() == before


def _reader(log, fail_at=None):
    def read(indices, stats):
        for i in indices:
            if i == fail_at:
                raise OSError("decoder: corrupt packet")
            stats["decoded"] = stats.get("decoded", 0) + 1
            log.append((threading.current_thread().name, int(i)))
            yield int(i), np.full((2, 2), i % 256, np.uint8)
    return read


@pytest.mark.parametrize("n_frames,n,group", [(200, 2, 16), (201, 2, 16), (15, 2, 16), (100, 3, 7), (0, 2, 16)])
def test_split_decoders_give_every_frame_once_in_order(n_frames, n, group):
    log: list = []
    idx = np.arange(5, 5 + 2 * n_frames, 2)  # any sorted indices
    a = DecodeAhead.split(_reader(log), idx, n, group=group, depth=4 * group)
    got = [i for i, _ in a]
    assert got == idx.tolist()
    assert sorted(i for _, i in log) == idx.tolist()  # decoded once each
    assert a.stats.get("decoded", 0) == idx.size
    # alternate blocks: block b went to thread b % n (when there are that many blocks)
    by_thread = {}
    for name, i in log:
        by_thread.setdefault(name, []).append(i)
    if idx.size > group:
        assert len(by_thread) == min(n, -(-idx.size // group))
        first = {name: (np.searchsorted(idx, v[0]) // group) for name, v in by_thread.items()}
        assert sorted(first.values()) == list(range(len(by_thread)))
    assert not any(t.is_alive() for t in a._threads)


def test_split_decoder_error_reaches_the_consumer_and_close_stops_the_others():
    before = threading.active_count()
    with pytest.raises(OSError, match="corrupt packet"):
        for _ in DecodeAhead.split(_reader([], fail_at=21), np.arange(10_000), 2, group=16):
            pass
    a = DecodeAhead.split(_reader([]), np.arange(10_000), 2, group=16)
    a.close()
    assert not any(t.is_alive() for t in a._threads) and threading.active_count() == before


def _work(calls):
    def work(p, block):
        calls.append((threading.current_thread().name, p))
        return [i for i, _ in block]
    return work


@pytest.mark.parametrize("kind", ["split", "spans"])
def test_work_runs_in_the_decoder_threads_and_its_results_come_in_order(kind):
    """With `work`, each thread hands over what it made of each block (here the block's indices), in the
    threads' frame order: the blocks, joined, are every frame once, in order; thread p is always p."""
    idx = np.arange(3, 3 + 300)
    calls: list = []
    if kind == "split":
        a = DecodeAhead.split(_reader([]), idx, 2, group=16, work=_work(calls))
    else:
        spans = [idx[a:b] for a, b in ((0, 70), (70, 130), (130, 131), (131, 300))]  # one span of one frame
        a = DecodeAhead.spans(lambda mine, st: _reader([])(np.concatenate(mine), st), spans, 2, group=16,
                              work=_work(calls))
    assert a.measures
    blocks = list(a)
    assert [i for b in blocks for i in b] == idx.tolist()
    assert all(0 < len(b) <= 16 for b in blocks)
    assert all(name != threading.main_thread().name for name, _ in calls)
    assert {name: {p for n, p in calls if n == name} for name, _ in calls} == \
        {name: {int(name.rsplit("-", 1)[1])} for name, _ in calls}  # thread heaparchive-decode-p does p's
    assert not any(t.is_alive() for t in a._threads)


def test_an_error_in_the_work_reaches_the_consumer():
    def work(p, block):
        if block[0][0] >= 64:
            raise ValueError("measure: bad frame")
        return block

    with pytest.raises(ValueError, match="bad frame"):
        for _ in DecodeAhead.split(_reader([]), np.arange(1000), 2, group=16, work=work):
            pass
