"""DecodeAhead: frames come in order, errors reach the consumer, close stops the helper thread."""

import threading

import numpy as np
import pytest

from heaparchive.pipeline.frames import DecodeAhead


def _frames(n, fail_at=None):
    for i in range(n):
        if i == fail_at:
            raise OSError("decoder: corrupt packet")
        yield i, np.full((2, 2), i, np.uint8)


def test_frames_in_order_and_the_thread_ends():
    a = DecodeAhead(_frames(200), {}, depth=8)  # more frames than the queue holds
    assert [i for i, _ in a] == list(range(200))
    assert not a._t.is_alive()


def test_an_error_in_the_decoder_reaches_the_consumer():
    with pytest.raises(OSError, match="corrupt packet"):
        for _ in DecodeAhead(_frames(50, fail_at=20), {}, depth=4):
            pass


def test_close_without_reading_stops_a_blocked_producer():
    before = threading.active_count()
    a = DecodeAhead(_frames(10_000), {}, depth=4)  # the producer blocks on the full queue
    a.close()
    assert not a._t.is_alive() and threading.active_count() == before
