"""Frames decoded in helper threads ahead of the measuring (one worker).

FFmpeg and the measure kernels release the GIL, so decoding the next frames
overlaps with measuring the current batch: a task costs about
max(decode, measure) instead of their sum.

Frames cross between the threads in blocks of `group`: each hand-over costs
a queue wake-up and a GIL switch, so frames handed over one by one would lose
most of the overlap (docs/benchmarks.md, "Notes moved from the code").

All-intra video (every frame a seek point: MJPEG, frame folders) can be
decoded by several helper threads at once, each with its own decoder, taking
alternate blocks: its frames do not depend on each other, so none is decoded
twice. FFmpeg itself has no frame threads for MJPEG (docs/benchmarks.md).
"""

from __future__ import annotations

import queue
import threading
from typing import Callable, Iterator

import numpy as np

__all__ = ["DecodeAhead", "BLOCK"]

BLOCK = 16  # frames per hand-over (the measure batch)

Reader = Callable[[np.ndarray, dict], Iterator[tuple[int, np.ndarray]]]


class _Counts:
    """The decoded-frame counts of several readers, read as one (`get`)."""

    def __init__(self, parts: list[dict]):
        self._parts = parts

    def get(self, key: str, default=0):
        return sum(p.get(key, 0) for p in self._parts) if self._parts else default


class DecodeAhead:
    """Frames decoded in helper threads a few blocks ahead, from the moment it
    is made (so decoding can start while the caller is still busy, e.g. with
    the background model). Iterate it once: the frames come in order. `close`
    (also at the end of the iteration) stops the threads. `stats.get("decoded")`
    counts the frames the readers decoded.

    `DecodeAhead(frames, stats)`: one thread runs the frame iterator `frames`,
    whose reader counts in the dict `stats`. `DecodeAhead.split(reader,
    indices, n)`: n threads, thread p decoding blocks p, p+n, ... of `indices`
    with its own `reader(indices, stats)` (all-intra video only)."""

    def __init__(self, frames: Iterator[tuple[int, np.ndarray]], stats: dict, depth: int = 2 * BLOCK,
                 group: int = BLOCK):
        self._start([frames], [stats], depth, group)
        self.stats = stats

    @classmethod
    def split(cls, reader: Reader, indices: np.ndarray, n: int, *, depth: int = 2 * BLOCK,
              group: int = BLOCK) -> "DecodeAhead":
        indices = np.asarray(indices, dtype=np.int64)
        group = max(1, int(group))
        n_blocks = -(-indices.size // group)
        n = max(1, min(int(n), n_blocks))
        mine = [np.concatenate([indices[b * group:(b + 1) * group] for b in range(p, n_blocks, n)])
                if p < n_blocks else indices[:0] for p in range(n)]
        parts: list[dict] = [{} for _ in range(n)]
        self = cls.__new__(cls)
        self._start([reader(m, s) for m, s in zip(mine, parts)], parts, depth, group)
        self.stats = _Counts(parts) if n > 1 else parts[0]
        return self

    def _start(self, sources: list, parts: list[dict], depth: int, group: int) -> None:
        self._group = max(1, int(group))
        per_queue = max(1, int(depth) // (self._group * len(sources)))
        self._qs = [queue.Queue(maxsize=per_queue) for _ in sources]
        self._done = object()
        self._failure: list[BaseException] = []
        self._stop = threading.Event()
        self._threads = [threading.Thread(target=self._produce, args=(src, q), daemon=True,
                                          name=f"heaparchive-decode-{k}")
                         for k, (src, q) in enumerate(zip(sources, self._qs))]
        for t in self._threads:
            t.start()

    def _produce(self, frames, q: queue.Queue) -> None:
        # every block but the very last holds `group` frames, so grouping each
        # thread's own frames by `group` gives back exactly its blocks
        block: list = []
        try:
            for item in frames:
                if self._stop.is_set():
                    return
                block.append(item)
                if len(block) >= self._group:
                    q.put(block)
                    block = []
            if block:
                q.put(block)
        except BaseException as e:  # handed to the consumer
            self._failure.append(e)
        finally:
            q.put(self._done)

    def __iter__(self) -> Iterator[tuple[int, np.ndarray]]:
        k = 0
        try:
            while (block := self._qs[k % len(self._qs)].get()) is not self._done:
                yield from block
                k += 1
        finally:
            self.close()
        if self._failure:
            raise self._failure[0]

    def close(self) -> None:
        self._stop.set()
        for t, q in zip(self._threads, self._qs):
            while t.is_alive():  # unblock a producer waiting on a full queue
                try:
                    q.get_nowait()
                except queue.Empty:
                    t.join(0.01)
