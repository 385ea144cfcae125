"""The one decode pass: frame chunks measured in parallel by Dask.

Each task opens the video itself, seeks exactly to its first frame, decodes its
range and reduces every frame to a few numbers and two thin lines (surface
heights per column, the wall pixel line). Only those small arrays travel back,
so memory does not grow with the video's frame size, and results do not depend
on the number of workers or the scheduler: chunks are put back in frame order.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np

from ..inputs.video import VideoInfo, read_frames
from . import kernels

ProgressFn = Callable[[int, int], None]  # (frames done, frames total)


@dataclass(frozen=True)
class ChunkJob:
    path: str
    info: VideoInfo
    start: int
    stop: int
    stride: int
    setup: kernels.MeasureSetup
    keep_surface: bool
    keep_wall: bool
    decoder_threads: int = 1

    @property
    def n_out(self) -> int:
        return len(range(self.start, self.stop, self.stride))


def chunk_jobs(path: Path, info: VideoInfo, setup: kernels.MeasureSetup, *, chunk_frames: int, stride: int,
               start: int = 0, stop: int | None = None, keep_surface: bool = True, keep_wall: bool = True,
               decoder_threads: int = 1) -> list[ChunkJob]:
    stop = info.n_frames if stop is None else min(stop, info.n_frames)
    span = max(stride, (chunk_frames // stride) * stride)  # chunk boundaries on the stride grid
    return [ChunkJob(str(path), info, s, min(s + span, stop), stride, setup, keep_surface, keep_wall, decoder_threads)
            for s in range(start, stop, span)]


def run_chunk(job: ChunkJob) -> dict:
    """Decode and measure one chunk (runs in a worker)."""
    idx: list[int] = []
    batch: list[np.ndarray] = []
    outs: list[dict] = []
    for i, frame in read_frames(job.path, job.info, job.start, job.stop, step=job.stride, threads=job.decoder_threads):
        idx.append(i)
        batch.append(frame)
        if len(batch) == 32:
            outs.append(kernels.measure(batch, job.setup, keep_surface=job.keep_surface, keep_wall=job.keep_wall))
            batch = []
    if batch:
        outs.append(kernels.measure(batch, job.setup, keep_surface=job.keep_surface, keep_wall=job.keep_wall))
    if len(idx) != job.n_out:
        raise RuntimeError(f"decoded {len(idx)} frames of {job.n_out} in frames {job.start}..{job.stop}")
    res = kernels.concat(outs)
    res["index"] = np.asarray(idx, dtype=np.int64)
    return res


def run_jobs(jobs: list[ChunkJob], *, workers: int = 1, scheduler: str | None = None,
             progress: ProgressFn | None = None) -> dict:
    """Run every chunk with Dask and concatenate in frame order.

    scheduler: None/"threads" (local threads), "processes", "sync", or the address
    of a Dask distributed scheduler ("tcp://host:8786")."""
    total = sum(j.n_out for j in jobs)
    if not jobs:
        return kernels.concat([])
    done = 0

    def tick(job: ChunkJob) -> None:
        nonlocal done
        done += job.n_out
        if progress:
            progress(done, total)

    if scheduler and "://" in scheduler:
        from distributed import Client, as_completed

        with Client(scheduler) as client:
            futures = client.map(run_chunk, jobs, pure=False)
            order = {f.key: k for k, f in enumerate(futures)}
            results: list = [None] * len(jobs)
            for fut in as_completed(futures):
                k = order[fut.key]
                results[k] = fut.result()
                tick(jobs[k])
        return _cat(results)

    import dask
    from dask.callbacks import Callback

    tasks = [dask.delayed(run_chunk, pure=True)(j, dask_key_name=f"chunk-{k}") for k, j in enumerate(jobs)]
    by_key = {f"chunk-{k}": j for k, j in enumerate(jobs)}

    class _Progress(Callback):
        def _posttask(self, key, result, dsk, state, worker_id):
            if key in by_key:
                tick(by_key[key])

    sched = scheduler or ("sync" if workers <= 1 else "threads")
    with _Progress():
        results = dask.compute(*tasks, scheduler=sched, num_workers=max(1, workers))
    return _cat(list(results))


def _cat(results: list[dict]) -> dict:
    out = kernels.concat(results)
    if "index" in out and len(out["index"]) > 1 and np.any(np.diff(out["index"]) <= 0):
        raise RuntimeError("frame chunks came back out of order")
    return out


class ProgressPrinter:
    """frames done, rate and time left, on one self-overwriting terminal line."""

    def __init__(self, label: str, stream, every_s: float = 0.5):
        self.label, self.stream, self.every = label, stream, every_s
        self.t0 = time.monotonic()
        self.last = 0.0

    def __call__(self, done: int, total: int) -> None:
        now = time.monotonic()
        if now - self.last < self.every and done < total:
            return
        self.last = now
        el = max(now - self.t0, 1e-9)
        rate = done / el
        left = (total - done) / rate if rate > 0 else float("inf")
        self.stream.write(f"\r{self.label}: {done}/{total} frames  {rate:6.0f} fps  {left:5.0f} s left ")
        if done >= total:
            self.stream.write("\n")
        self.stream.flush()
