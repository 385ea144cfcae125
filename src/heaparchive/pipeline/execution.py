"""How a run's decode passes are carried out: one pure decision, a frozen plan.

Everything that depends on where the tasks run (one local worker, several,
a distributed cluster) and on the video (inter-coded or all-intra) is
decided here, from the video's description and the spec alone: the decoder
of the tasks, whether its thread count is tried out, whether the space-time
rows go to files, whether the full-rate pass stops itself at the open end,
how big the tasks are, and how much of the coarse pass is decoded while the
background model is built. `run_passes` carries the plan out.

One worker: the decoder runs in a helper thread that overlaps with measuring
(`decode_ahead.DecodeAhead`), FFmpeg's own frame threads use the CPU the
measuring leaves, and after the decoder trials the pass is one task when its
space-time rows go to files or there are none (each task boundary idles the
decoder while the last batches are measured and the next task opens and
seeks; progress is reported within the task). On all-intra video,
INTRA_DECODERS single-threaded decoders take alternate blocks instead, and on
inter-coded video whose seek points come often enough, alternate spans that
start at seek points (`spans_fit`; one decoder with the thread trials
otherwise); those decoders also measure what they decode. A run computed
beside others (`shared`: a batch) decodes with one single-threaded decoder
in the thread that measures (the other runs keep the other cores busy).
Several local workers: each task decodes single-threaded in its own thread,
in tasks big enough that seeking costs little (two per worker per pass).
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..inputs.video import VideoInfo, is_intra
from . import decoder_tuning
from .decode_ahead import span_frames
from .passes import CoarsePlan, coarse_plan
from .spec import PipelineSpec
from .tasks import BATCH, DecoderSettings, OutputSettings

#: FFmpeg threads of the decoder with one worker (0: FFmpeg's choice); several workers decode single-threaded
ONE_WORKER_DECODER_THREADS = 0

#: one worker: decoder threads taking alternate blocks of all-intra video, or alternate spans from seek
#: points of inter-coded video (`decode_ahead`); one on a single core, where a second would only take
#: turns with the first and the measuring
INTRA_DECODERS = max(1, min(2, os.cpu_count() or 1))

#: keyframes measured at a time by a head-only coarse pass (it stops at the first sand)
HEAD_BATCH = 4

#: decoded frames the coarse pass may hold while the background model is built
PREFETCH_BYTES = 64 * 2**20

#: tasks of one worker's pass when its space-time rows stay in memory (a one-task
#: pass would hold them twice: its batches, then their concatenation)
IN_MEMORY_TASK_FRAMES = 1024


@dataclass(frozen=True)
class ExecutionPlan:
    """How the passes of one run are carried out (see `plan_execution`)."""

    workers: int
    scheduler: str | None
    one_worker: bool  # one local worker: tasks one at a time, each decoding ahead in a helper thread
    local: bool  # the workers share this machine's disk (not a distributed cluster)
    coarse: CoarsePlan | None  # the coarse pass (None: no skip strategy, one full-rate pass)
    coarse_to_fine: bool  # full rate only around t0 and the transition, widened until it is trusted
    streaming: bool  # the full-rate tasks stop themselves at the open end (`tasks.StopWatch`)
    decoder: DecoderSettings  # of the full-rate tasks (the tuner is made per pass, see `tunes`)
    tune: bool  # one worker's single decoder: its thread count is tried out on the first tasks
    outputs: OutputSettings  # the space-time products kept (the spill files are made per pass)
    spill_dir: Path | None  # the space-time rows go to files here as the tasks make them (None: in memory)
    prefetch_depth: int  # coarse frames decoded ahead while the background model is built (0: none)
    prefetch_threads: int  # FFmpeg threads of that decoder
    min_chunk_frames: int  # `decode.chunk_frames`: the smallest task

    @property
    def rows_in_memory(self) -> bool:
        """Space-time products are kept, in memory."""
        return (self.outputs.keep_surface or self.outputs.keep_wall) and self.spill_dir is None

    @property
    def coarse_batch(self) -> int:
        """Frames measured together in the coarse pass: few for a head-only pass."""
        return HEAD_BATCH if self.coarse is not None and self.coarse.head else BATCH

    @property
    def coarse_decoder(self) -> DecoderSettings:
        return DecoderSettings(threads=self.decoder.threads, keyframes_only=self.coarse.keyframes_only,
                               decode_ahead=self.decoder.decode_ahead, decoders=self.decoder.decoders)

    def chunk_frames(self, n: int) -> int:
        """Frames per task of a pass of n frames. One worker: the whole pass (rows in
        files or none), else IN_MEMORY_TASK_FRAMES; several local workers: two tasks
        per worker; a cluster: `decode.chunk_frames`. Never fewer than that."""
        if self.one_worker:
            return max(self.min_chunk_frames, IN_MEMORY_TASK_FRAMES if self.rows_in_memory else n)
        if self.local:
            return max(self.min_chunk_frames, -(-n // (2 * max(1, self.workers))))
        return self.min_chunk_frames

    def tunes(self, n_frames: int) -> bool:
        """A pass of n frames tries out the decoder thread count (long enough for the trials)."""
        return self.tune and n_frames >= decoder_tuning.MIN_FRAMES


def spans_fit(info: VideoInfo) -> bool:
    """Inter-coded video whose seek points come often enough that it can be cut into spans of
    `decode_ahead.span_frames` for two decoders (`DecodeAhead.spans`), and long enough to be
    worth it (four spans at least)."""
    key = np.flatnonzero(info.keyframe)
    if key.size < 2:
        return False
    target = span_frames(info.width, info.height)
    return bool(np.median(np.diff(key)) <= target and info.n_frames >= 4 * target)


def one_worker(workers: int, scheduler: str | None) -> bool:
    """One local worker: tasks run one at a time, each decoding ahead in a helper thread."""
    return workers <= 1 and not scheduler


def shared_stop(scheduler: str | None) -> bool:
    """The tasks run as threads of this process, so they can share a `tasks.StopWatch`."""
    return scheduler in (None, "sync", "threads")


def prefetch_depth(info: VideoInfo, cp: CoarsePlan) -> int:
    """How far the coarse pass decodes ahead during the setup: the whole pass when
    its frames fit in PREFETCH_BYTES (a decoded 4:2:0 frame holds ~1.5 bytes per
    pixel), at least two batches; a head-only pass stops early, so 2."""
    if cp.head:
        return 2
    per_frame = max(1.0, 1.5 * info.width * info.height)
    return int(min(cp.indices.size, max(2 * BATCH, PREFETCH_BYTES // per_frame)))


def _prefetch(info: VideoInfo, cp: CoarsePlan | None, single: bool, scheduler: str | None) -> int:
    """Coarse frames to decode during the setup, on the core it leaves (0: none). Several
    workers: only a pass that fits, the rest is theirs to share; a head-only pass
    stops at the first sand, so little is decoded ahead of it."""
    if cp is None or not shared_stop(scheduler):
        return 0
    depth = prefetch_depth(info, cp)
    return depth if single or cp.head or depth >= cp.indices.size else 0


def plan_execution(info: VideoInfo, spec: PipelineSpec, *, workers: int = 1, scheduler: str | None = None,
                   spill_dir: Path | None = None, shared: bool = False) -> ExecutionPlan:
    """The execution plan of a run's passes over `info` with `spec`, run by `workers`
    local workers or `scheduler` ("sync", "threads", "processes" or a Dask
    scheduler's address); `spill_dir`: a folder for the space-time rows (used
    unless the workers do not share this machine's disk). `shared`: one worker
    among other runs computed at the same time (a batch), so one core's worth of
    decoding: a single single-threaded decoder in the measuring thread (no hand-over), nothing tried
    out. Pure."""
    d = spec.decode
    single = one_worker(workers, scheduler)
    local = not (scheduler and "://" in scheduler)
    split = single and not shared and INTRA_DECODERS > 1 and (is_intra(info) or spans_fit(info))
    tune = single and not split and not shared  # the decoder trials choose FFmpeg's threads or none
    space_time = spec.products.surface or spec.products.wall_line
    cp = coarse_plan(info, d, streaming=shared_stop(scheduler))
    streaming = (shared_stop(scheduler) and d.stop_at_open_end and d.coarse_stride <= 0
                 and not is_intra(info) and (cp is None or cp.head))
    return ExecutionPlan(
        workers=workers, scheduler=scheduler, one_worker=single, local=local, coarse=cp,
        coarse_to_fine=cp is not None and d.coarse_stride > 0, streaming=streaming,
        decoder=DecoderSettings(threads=ONE_WORKER_DECODER_THREADS if tune else 1, decode_ahead=single and not shared,
                                decoders=INTRA_DECODERS if split else 1),
        tune=tune,
        outputs=OutputSettings(keep_surface=spec.products.surface, keep_wall=spec.products.wall_line),
        spill_dir=spill_dir if spill_dir is not None and space_time and local else None,
        prefetch_depth=_prefetch(info, cp, single, scheduler),
        prefetch_threads=ONE_WORKER_DECODER_THREADS if single and not shared else 1,
        min_chunk_frames=d.chunk_frames)
