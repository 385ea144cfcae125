"""The tasks of a decode pass: which frames each one decodes, and how.

Each task opens the video itself, seeks exactly to its first frame, decodes its
frames (skipping undecoded the ones it does not need when the codec allows)
and reduces every frame to a few numbers and two thin lines (surface heights
per column, the wall pixel line). Only those small arrays travel back, so
memory does not grow with the frame count or size (`schedule` runs the tasks
and puts them back in frame order).
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Callable, Iterator

import numpy as np

from .. import _malloc
from ..inputs.video import VideoInfo, is_intra, read_frames, read_spans
from . import decoder_tuning, stages
from .decode_ahead import BLOCK, DecodeAhead, keyframe_spans, span_frames
from .decoder_tuning import DecoderTuner
from .passes import StopRule, stop_frame

BATCH = BLOCK  # frames measured together (small enough to stay in cache), one hand-over of the decoder


@dataclass(frozen=True)
class DecoderSettings:
    """How a task decodes its frames."""

    threads: int = 1  # FFmpeg's frame threads (0: FFmpeg's choice)
    keyframes_only: bool = False
    decode_ahead: bool = True  # decode in a helper thread (one worker); else in the task's own thread
    decoders: int = 1  # all-intra video, decoding ahead: helper threads decoding alternate blocks
    tuner: DecoderTuner | None = None  # one worker: the decoder thread count is tried out, then chosen
    trial: int | None = None  # this task's trial for `tuner` (None: after the trials)

    def thread_count(self) -> int:
        """The threads this task decodes with: its trial's, the tuner's choice, or `threads`."""
        return self.tuner.threads(self.trial) if self.tuner is not None else self.threads


@dataclass(frozen=True)
class OutputSettings:
    """What a task keeps of each frame, and where its 2-D outputs go."""

    keep_surface: bool = True
    keep_wall: bool = True
    spill: dict | None = None  # name -> spill.RowFile: 2-D outputs written there, not returned


@dataclass(frozen=True)
class ChunkJob:
    path: str
    info: VideoInfo
    indices: np.ndarray
    setup: stages.MeasureSetup
    decoder: DecoderSettings = field(default_factory=DecoderSettings)
    outputs: OutputSettings = field(default_factory=OutputSettings)
    dest_rows: np.ndarray | None = None  # each frame's row in the `outputs.spill` files
    stop: StopWatch | None = None  # stop decoding where this rule fires (tasks of one pass share it)
    batch: int = BATCH  # frames measured together (and between two looks at `stop`)

    @property
    def n_out(self) -> int:
        return int(self.indices.size)


class StopWatch:
    """The frame after which a pass needs nothing (`bound`), shared by the tasks
    of one pass in this process: a task that sees its `StopRule` fire lowers it,
    and tasks stop at it or are skipped when they start past it. Each task's
    own bound is valid for the whole pass (`passes.stop_frame`), so sharing is
    only a saving: a copy in another process starts afresh (no lock travels)."""

    def __init__(self, rule: StopRule):
        self.rule = rule
        self.bound: int | None = None
        self._lock = threading.Lock()

    def lower(self, frame: int) -> None:
        with self._lock:
            if self.bound is None or frame < self.bound:
                self.bound = int(frame)

    def past(self, frame: int) -> bool:
        b = self.bound
        return b is not None and frame > b

    def __reduce__(self):
        return (StopWatch, (self.rule,))


def chunk_jobs(path: Path, info: VideoInfo, setup: stages.MeasureSetup, indices: np.ndarray, *,
               chunk_frames: int, decoder: DecoderSettings = DecoderSettings(),
               outputs: OutputSettings = OutputSettings(), rows: np.ndarray | None = None,
               stop: StopWatch | None = None, batch: int = BATCH) -> list[ChunkJob]:
    """Split sorted frame indices into tasks of chunk_frames frames; a gap of
    more than chunk_frames frames also starts a new task (its own seek).
    With `outputs.spill` (name -> RowFile), frame indices[i] writes its 2-D outputs to row rows[i].

    On inter-coded video a task grows by up to a quarter so that the next one
    starts at a seek point (a task seeks to the seek point before its first
    frame and decodes from there: so no frame is decoded twice).
    With `decoder.tuner`, the first tasks are its trials (`decoder_tuning`);
    `decoder.decoders`: see `decode_ahead.DecodeAhead.split`."""
    indices = np.asarray(indices, dtype=np.int64)
    key = None if info.keyframe.all() else info.keyframe
    tuner = decoder.tuner
    sizes = [decoder_tuning.TRIAL_FRAMES] * len(decoder_tuning.TRIAL_ORDER) if tuner is not None else []
    jobs: list[ChunkJob] = []
    start = 0
    k = 1

    def emit(a: int, b: int) -> None:
        trial = len(jobs) if tuner is not None and len(jobs) < len(sizes) else None
        jobs.append(ChunkJob(path=str(path), info=info, indices=indices[a:b], setup=setup,
                             decoder=replace(decoder, trial=trial), outputs=outputs,
                             dest_rows=None if rows is None else np.asarray(rows[a:b], dtype=np.int64),
                             stop=stop, batch=batch))

    while k <= indices.size:
        size = sizes[len(jobs)] if len(jobs) < len(sizes) else chunk_frames
        if k == indices.size or indices[k] - indices[k - 1] > chunk_frames:
            emit(start, k)
            start = k
        elif k - start >= size:
            if key is not None:  # move the split to a seek point close after it
                end = min(indices.size, k + max(1, size // 4))
                gap = np.flatnonzero(np.diff(indices[k - 1:end]) > chunk_frames)
                end = k + int(gap[0]) if gap.size else end
                hit = np.flatnonzero(key[indices[k:end]])
                k = k + int(hit[0]) if hit.size else k
            emit(start, k)
            start = k
        k += 1
    return jobs


def _read(job: ChunkJob, stats: dict, indices: np.ndarray | None = None) -> Iterator[tuple[int, np.ndarray]]:
    return read_frames(job.path, job.info, indices=job.indices if indices is None else indices,
                       threads=job.decoder.thread_count(), crop=job.setup.crop,
                       keyframes_only=job.decoder.keyframes_only, stats=stats, colour=job.setup.projection)


def start_decoding(path: str | Path, info: VideoInfo, indices: np.ndarray, *, crop, threads: int,
                   keyframes_only: bool = False, depth: int = 2 * BATCH, colour=None) -> DecodeAhead:
    """Start decoding these frames now, in a helper thread, at most `depth`
    ahead; hand the result to `run_chunk` with a job of the same frames (see
    `DecodeAhead`). One thread even on all-intra video: a second one would
    slow down the background model being built meanwhile."""
    stats: dict = {}
    return DecodeAhead(read_frames(path, info, indices=indices, threads=threads, crop=crop,
                                   keyframes_only=keyframes_only, stats=stats, colour=colour), stats, depth,
                       group=min(BATCH, depth))


def run_chunk(job: ChunkJob, ahead: DecodeAhead | None = None,
              on_frames: Callable[[int], None] | None = None) -> dict:
    """Decode and measure one task's frames (runs in a worker).

    With one worker the decoder runs a few batches ahead in a helper thread
    (`DecodeAhead`; `ahead` when the caller started it already, see
    `start_decoding`), or in `job.decoder.decoders` of them on all-intra video
    (alternate blocks) and on inter-coded video (alternate spans), which then
    measure the frames they decode (`_measurer`): this thread keeps the
    results in order, looks at the stop rule and writes the 2-D rows.
    With several workers, each task decodes in its own thread: the other
    workers keep the cores busy, and a frame is measured on the core that just
    decoded it (no hand-over between threads, the frame still in cache).

    With `job.stop`, the task ends early (and fewer frames than asked come
    back) past the frame where the pass needs nothing more (`StopWatch`).
    `on_frames(n)`: told the frames measured so far after each batch (the
    progress of a long task, in the caller's thread)."""
    t_start = time.perf_counter()
    if job.stop is not None and job.stop.past(int(job.indices[0])):
        if ahead is not None:
            ahead.close()
        return _empty_result()
    frames, stats = _frame_source(job, ahead)
    batches = _Batches(job, on_frames)
    stopped = _measure_until_stop(job, frames, batches)
    batches.flush()
    n = len(batches.index)
    if n != job.n_out and not stopped:
        raise RuntimeError(f"decoded {n} of {job.n_out} frames in {job.indices[0]}..{job.indices[-1]}")
    if job.decoder.tuner is not None and job.decoder.trial is not None and n:
        job.decoder.tuner.record(job.decoder.trial, n, time.perf_counter() - t_start)
    return batches.result(stats)


def _frame_source(job: ChunkJob, ahead: DecodeAhead | None) -> tuple[Iterator[tuple[int, np.ndarray]], dict]:
    """The task's decoded frames and the dict counting them: `ahead` when given,
    else helper threads started now (`decoder.decode_ahead`), else a reader in
    this thread."""
    if ahead is None and job.decoder.decode_ahead:
        group = min(BATCH, job.batch)
        if job.decoder.decoders > 1 and is_intra(job.info):
            ahead = DecodeAhead.split(lambda idx, st: _read(job, st, idx), job.indices, job.decoder.decoders,
                                      group=group, work=_measurer(job))
        elif job.decoder.decoders > 1 and not job.decoder.keyframes_only:  # inter-coded: spans from seek points
            spans = keyframe_spans(job.indices, job.info.keyframe, span_frames(job.info.width, job.info.height))
            ahead = DecodeAhead.spans(lambda sp, st: read_spans(job.path, job.info, sp, crop=job.setup.crop, stats=st,
                                                                 colour=job.setup.projection),
                                      spans, job.decoder.decoders, group=group, work=_measurer(job))
        else:
            own: dict = {}
            ahead = DecodeAhead(_read(job, own), own, group=group)
    if ahead is not None:
        return ahead, ahead.stats
    stats: dict = {}
    return _read(job, stats), stats


def _measurer(job: ChunkJob) -> Callable[[int, list], tuple[list[int], dict]]:
    """What each decoder thread of a task does with a block of its frames: measure it there, with a
    surface search state of its own (`DecodeAhead` work). The frame is measured on the core that just
    decoded it, and what crosses between the threads is a few kB of results a frame instead of the frame;
    the heights do not depend on the state (it only saves work) nor on how frames are grouped, so the
    products are those of measuring every frame in the task's thread."""
    states: dict[int, object] = {}

    def work(p: int, block: list) -> tuple[list[int], dict]:
        state = states.get(p)
        if state is None:  # thread p's own, made on its first block (one key per thread)
            state = states[p] = stages.search_state()
        return [i for i, _ in block], _measure(job, [f for _, f in block], state)
    return work


def _measure(job: ChunkJob, frames: list[np.ndarray], state) -> dict:
    """One batch of the task's frames measured, with what the task keeps of them."""
    return stages.measure(frames, job.setup, keep_surface=job.outputs.keep_surface,
                          keep_wall=job.outputs.keep_wall, state=state)


def _measure_until_stop(job: ChunkJob, frames, batches: _Batches) -> bool:
    """Hand every frame to `batches` (from decoders that measure, every measured block:
    `_take_until_stop`), up to the pass's stop bound; True when it stopped there (the decoder is
    closed then)."""
    if isinstance(frames, DecodeAhead) and frames.measures:
        return _take_until_stop(job, frames, batches)
    watch = job.stop
    for i, frame in frames:
        if watch is not None and watch.past(i):
            frames.close()  # the helper thread, or the decoder of the task's own generator
            return True
        batches.add(i, frame)
    return False


def _take_until_stop(job: ChunkJob, blocks: DecodeAhead, batches: _Batches) -> bool:
    """`_measure_until_stop` of measured blocks: a block that reaches past the stop bound gives its
    frames before it."""
    watch = job.stop
    for idx, out in blocks:
        n = len(idx) if watch is None else next((j for j, i in enumerate(idx) if watch.past(i)), len(idx))
        if n:
            batches.take(idx[:n], out if n == len(idx) else {k: v[:n] for k, v in out.items()})
        if n < len(idx):
            blocks.close()
            return True
    return False


class _Batches:
    """One task's frames measured `job.batch` at a time: the per-frame results
    kept, the 2-D outputs written to their spill rows, the stop rule looked
    at after each batch."""

    def __init__(self, job: ChunkJob, on_frames: Callable[[int], None] | None):
        self.job = job
        self.on_frames = on_frames
        self.index: list[int] = []
        self.frames: list[np.ndarray] = []
        self.outs: list[dict] = []
        self.tail = (np.zeros(0, np.int64), np.zeros(0), np.zeros(0))  # the last frames a stop-rule run may start in
        self.search = stages.search_state()  # the surface search's memory of the task's last frame

    def add(self, i: int, frame: np.ndarray) -> None:
        self.index.append(i)
        self.frames.append(frame)
        if len(self.frames) >= self.job.batch:
            self.flush()

    def flush(self) -> None:
        """Measure the frames held (if any)."""
        if not self.frames:
            return
        job = self.job
        out = _measure(job, self.frames, self.search)
        batch_index = self.index[-len(self.frames):]
        self.frames.clear()
        self._keep(batch_index, out)

    def take(self, batch_index: list[int], out: dict) -> None:
        """A batch measured elsewhere (by a decoder thread, `_measurer`), the next in frame order."""
        self.index.extend(batch_index)
        self._keep(batch_index, out)

    def _keep(self, batch_index: list[int], out: dict) -> None:
        """A measured batch: the stop rule looked at, its 2-D outputs written to their rows, the rest kept."""
        job = self.job
        if job.stop is not None:
            self._look_for_stop(batch_index, out)
        if job.outputs.spill:  # 2-D outputs go to their rows now: no task-sized array is built
            rows = job.dest_rows[np.searchsorted(job.indices, batch_index)]
            for name, rf in job.outputs.spill.items():
                if name in out:
                    rf.write_rows(rows, out.pop(name))
        self.outs.append(out)
        if self.on_frames is not None:
            self.on_frames(len(self.index))

    def _look_for_stop(self, batch_index: list[int], out: dict) -> None:
        """Lower the pass's stop bound where its rule fires in this batch (and the
        last frames of the one before, where a run of the rule may have started)."""
        rule = self.job.stop.rule
        ii = np.r_[self.tail[0], np.asarray(batch_index, np.int64)]
        xx = np.r_[self.tail[1], out["X"]]
        aa = np.r_[self.tail[2], out["area"]]
        f = stop_frame(ii, xx, aa, rule)
        if f is not None:
            self.job.stop.lower(f)
        k = max(1, rule.persist) - 1
        self.tail = (ii[ii.size - k:], xx[xx.size - k:], aa[aa.size - k:]) if k else self.tail

    def result(self, stats: dict) -> dict:
        """The task's result: per-frame arrays, frame indices, frames decoded."""
        if not self.index:
            return _empty_result(stats)
        res = stages.concat(self.outs)
        self.outs.clear()
        res["index"] = np.asarray(self.index, dtype=np.int64)
        res["decoded"] = np.asarray([stats.get("decoded", 0)], dtype=np.int64)
        _malloc.trim()  # the task's decoder buffers are freed now (see heaparchive._malloc)
        return res


def _empty_result(stats: dict | None = None) -> dict:
    res = stages.concat([])
    res["decoded"] = np.asarray([(stats or {}).get("decoded", 0)], dtype=np.int64)
    return res
