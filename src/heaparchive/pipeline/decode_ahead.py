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
Inter-coded video is cut into spans that start at seek points instead.

With several threads, each can also do the work of its blocks (`work`: the
pipeline measures them there) and hand over the results: the frame is used on
the core that decoded it, and a few kB a frame cross between the threads
instead of the frame (docs/benchmarks.md, "Issue 17, third round").
"""

from __future__ import annotations

import queue
import threading
from typing import Callable, Iterator

import numpy as np

__all__ = ["DecodeAhead", "BLOCK", "SPAN_BYTES", "span_frames", "keyframe_spans"]

BLOCK = 16  # frames per hand-over (the measure batch)

Reader = Callable[[np.ndarray, dict], Iterator[tuple[int, np.ndarray]]]
SpanReader = Callable[[list, dict], Iterator[tuple[int, np.ndarray]]]
#: work(p, block): what decoder thread p makes of a block of (index, frame) before handing it over
Work = Callable[[int, list], object]

_END = object()  # the end of a span in a `DecodeAhead.spans` queue


#: decoded frames one span may hold, in bytes (a decoded 4:2:0 frame holds ~1.5 bytes per pixel): each
#: decoder thread may run a whole span ahead of the consumer
SPAN_BYTES = 24 * 2**20


def span_frames(width: int, height: int) -> int:
    """Frames per span of inter-coded video split between decoders (`DecodeAhead.spans`)."""
    return int(max(2 * BLOCK, SPAN_BYTES // max(1, int(1.5 * width * height))))


def _per_queue(depth: int, group: int, n: int) -> int:
    """Blocks each of n queues holds so that all of them hold about `depth` frames (at least one)."""
    return max(1, int(depth) // (max(1, int(group)) * n))


def keyframe_spans(indices: np.ndarray, keyframe: np.ndarray, target: int) -> list[np.ndarray]:
    """The sorted frame `indices` cut into spans of at least `target` frames, each new span starting at a
    seek point (`keyframe[i]`), so that no frame is decoded by two decoders."""
    indices = np.asarray(indices, dtype=np.int64)
    cuts = [0]
    for j in np.flatnonzero(np.asarray(keyframe, bool)[indices]):
        if j - cuts[-1] >= target:
            cuts.append(int(j))
    cuts.append(indices.size)
    return [indices[a:b] for a, b in zip(cuts[:-1], cuts[1:]) if b > a]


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
        self._start([frames], [stats], _per_queue(depth, group, 1), group)

    @classmethod
    def split(cls, reader: Reader, indices: np.ndarray, n: int, *, depth: int = 2 * BLOCK,
              group: int = BLOCK, work: Work | None = None) -> "DecodeAhead":
        indices = np.asarray(indices, dtype=np.int64)
        group = max(1, int(group))
        n_blocks = -(-indices.size // group)
        n = max(1, min(int(n), n_blocks))
        mine = [np.concatenate([indices[b * group:(b + 1) * group] for b in range(p, n_blocks, n)])
                if p < n_blocks else indices[:0] for p in range(n)]
        parts: list[dict] = [{} for _ in range(n)]
        self = cls.__new__(cls)
        self._start([reader(m, s) for m, s in zip(mine, parts)], parts, _per_queue(depth, group, n), group,
                    work=work)
        return self

    @classmethod
    def spans(cls, reader: SpanReader, spans: list[np.ndarray], n: int, *, group: int = BLOCK,
              work: Work | None = None) -> "DecodeAhead":
        """n threads, thread p decoding spans p, p+n, ... (each starting at a seek point: inter-coded
        video) with its own `reader(its spans, stats)`, one open file each. The frames come back in
        order; each thread may run a whole span ahead (its queue holds one), so the threads decode at
        the same time even though the consumer takes one span after the other."""
        spans = [np.asarray(w, dtype=np.int64) for w in spans if len(w)]
        n = max(1, min(int(n), len(spans)))
        group = max(1, int(group))
        longest = max((w.size for w in spans), default=1)
        parts: list[dict] = [{} for _ in range(n)]
        self = cls.__new__(cls)
        per_queue = -(-longest // group) + 1  # a whole span and its end mark: a thread runs one span ahead
        self._start([reader(spans[p::n], parts[p]) for p in range(n)], parts, per_queue, group, spans, work)
        return self

    def _start(self, sources: list, parts: list[dict], per_queue: int, group: int,
               spans: list[np.ndarray] | None = None, work: Work | None = None) -> None:
        """One thread per source, each into its own queue of at most `per_queue` items; with `spans`,
        source p decodes spans p, p+n, ... and marks the end of each; with `work`, thread p hands
        `work(p, block)` over instead of each block."""
        n = len(sources)
        self._group = max(1, int(group))
        self._spans = spans
        self._work = work
        self.stats = _Counts(parts) if n > 1 else parts[0]
        self._qs = [queue.Queue(maxsize=per_queue) for _ in sources]
        self._done = object()
        self._failure: list[BaseException] = []
        self._stop = threading.Event()
        self._threads = [threading.Thread(target=self._produce,
                                          args=(k, src, q, None if spans is None else spans[k::n]), daemon=True,
                                          name=f"heaparchive-decode-{k}")
                         for k, (src, q) in enumerate(zip(sources, self._qs))]
        for t in self._threads:
            t.start()

    def _produce(self, p: int, frames, q: queue.Queue, mine: list[np.ndarray] | None) -> None:
        """Blocks of `group` frames into `q` (or what `work` makes of each, in this thread p). Every
        block but the very last holds `group` frames, so grouping each thread's own frames by `group`
        gives back exactly its blocks; with `mine` (its spans) the span's last block may be shorter and
        is followed by the span's end mark (`_END`), so that a frame the decoder did not give does not
        shift the spans."""
        block: list = []
        k = 0

        def put(b: list) -> None:
            q.put(b if self._work is None else self._work(p, b))

        try:
            for item in frames:
                if self._stop.is_set():
                    return
                while mine is not None and k < len(mine) and item[0] > mine[k][-1]:  # past span k: close it
                    if block:
                        put(block)
                        block = []
                    q.put(_END)
                    k += 1
                block.append(item)
                if len(block) >= self._group:
                    put(block)
                    block = []
            if block:
                put(block)
            for _ in range(k, len(mine) if mine is not None else 0):
                q.put(_END)
        except BaseException as e:  # handed to the consumer
            self._failure.append(e)
        finally:
            q.put(self._done)

    def __iter__(self) -> Iterator[tuple[int, np.ndarray]]:
        try:
            if self._spans is not None:
                yield from self._iter_spans()
            else:
                k = 0
                while (block := self._qs[k % len(self._qs)].get()) is not self._done:
                    yield from self._items(block)
                    k += 1
        finally:
            self.close()
        if self._failure:
            raise self._failure[0]

    def _iter_spans(self) -> Iterator[tuple[int, np.ndarray]]:
        n = len(self._qs)
        for s in range(len(self._spans)):
            q = self._qs[s % n]
            while (block := q.get()) is not _END:
                if block is self._done:  # the thread stopped (a failure, raised by __iter__)
                    return
                yield from self._items(block)

    @property
    def measures(self) -> bool:
        """The threads hand over what `work` made of each block, not the frames."""
        return self._work is not None

    def _items(self, block) -> list:
        """What the iteration gives of one handed-over block: its frames, or with `work` its one result."""
        return block if self._work is None else [block]

    def close(self) -> None:
        self._stop.set()
        for t, q in zip(self._threads, self._qs):
            while t.is_alive():  # unblock a producer waiting on a full queue
                try:
                    q.get_nowait()
                except queue.Empty:
                    t.join(0.01)
