"""Running a pass's tasks (`tasks.run_chunk`) in local threads or with Dask,
and putting the results back in frame order.

Locally the tasks run in threads of this process (one worker: one at a time,
in this thread), or in Dask's local processes; with the address of a Dask
distributed scheduler they go to its workers. Only each task's small arrays
travel back; `merge` puts them in frame order, so results do not depend on
the scheduler or the worker count.

Local threads start the tasks in frame order (`_run_in_order`), not in the
order Dask's local scheduler picks for independent tasks (it ran the last
tasks of a pass first): a pass's shared stop bound (`tasks.StopWatch`) can
only skip the tasks after the one that finds it, and the decoder trials
(`decoder_tuning`) must come before the tasks that use their choice.
"""

from __future__ import annotations

import time
from concurrent.futures import ThreadPoolExecutor
from typing import Callable

import numpy as np

from .. import __version__
from ..errors import InputError
from . import stages
from .tasks import ChunkJob, run_chunk

ProgressFn = Callable[[int, int], None]  # (frames done, frames total)

#: Seconds to wait for a distributed scheduler before refusing it (one try).
CONNECT_TIMEOUT_S = 5.0
#: Run on each worker by the builtin `eval`, so that nothing of heaparchive has to be unpickled there
#: (a worker without it would fail to load our function, not report): heaparchive's version, or the
#: import error (`client.run(..., on_error="return")` hands it back).
_PROBE = "getattr(__import__('heaparchive'), '__version__', '?')"


def is_distributed(scheduler: str | None) -> bool:
    return bool(scheduler and "://" in scheduler)


def version_problem(reports: dict[str, object], expected: str) -> str | None:
    """Why the workers (address -> version or error, as `client.run` returns them) cannot run our
    tasks, or None when every one has heaparchive `expected`."""
    if not reports:
        return "no worker is connected to it"
    bad = {w: v for w, v in sorted(reports.items()) if v != expected}
    if not bad:
        return None
    w, v = next(iter(bad.items()))
    what = f"cannot import heaparchive ({type(v).__name__}: {v})" if isinstance(v, BaseException) \
        else f"has heaparchive {v}"
    more = f" (and {len(bad) - 1} more)" if len(bad) > 1 else ""
    return f"worker {w}{more} {what}, not {expected}"


def check_scheduler(address: str, timeout_s: float = CONNECT_TIMEOUT_S) -> None:
    """Refuse, once and fast, a distributed scheduler that is not reachable or whose workers lack
    this heaparchive version: otherwise each run would wait 30 s, or the client hang."""
    from distributed import Client

    try:
        client = Client(address, timeout=timeout_s, set_as_default=False)
    except (OSError, TimeoutError) as e:
        raise InputError(f"--scheduler {address}: not reachable within {timeout_s:g} s ({type(e).__name__}); "
                         "start it (`dask scheduler`) or fix the address, or run without --scheduler") from None
    with client:
        reports = client.run(eval, _PROBE, on_error="return") if client.scheduler_info().get("workers") else {}
    why = version_problem(reports, __version__)
    if why is not None:
        raise InputError(f"--scheduler {address}: {why}; install heaparchive {__version__} on every worker "
                         f"(pip install heaparchive=={__version__}, or the same checkout) and restart them")


def run_jobs(jobs: list[ChunkJob], *, workers: int = 1, scheduler: str | None = None,
             progress: ProgressFn | None = None) -> dict:
    """Run every task and concatenate in frame order (see `run_job_parts`)."""
    return merge(run_job_parts(jobs, workers=workers, scheduler=scheduler, progress=progress))


def run_job_parts(jobs: list[ChunkJob], *, workers: int = 1, scheduler: str | None = None,
                  progress: ProgressFn | None = None) -> list[dict]:
    """Run every task: the task results, in task order (for `merge`).

    scheduler: None/"threads" (local threads), "processes", "sync", or the address
    of a Dask distributed scheduler ("tcp://host:8786")."""
    total = sum(j.n_out for j in jobs)
    if not jobs:
        return []
    done = 0

    def tick(job: ChunkJob) -> None:
        nonlocal done
        done += job.n_out
        if progress:
            progress(done, total)

    def part(n: int) -> None:  # frames measured so far by the running task (one local worker)
        progress(min(done + n, total), total)

    if is_distributed(scheduler):
        from distributed import Client, as_completed

        with Client(scheduler) as client:
            futures = client.map(run_chunk, jobs, pure=False)
            order = {f.key: k for k, f in enumerate(futures)}
            results: list = [None] * len(jobs)
            for fut in as_completed(futures):
                k = order[fut.key]
                results[k] = fut.result()
                tick(jobs[k])
        return results

    if scheduler in (None, "sync", "threads"):
        return _run_in_order(jobs, 1 if scheduler == "sync" else max(1, workers), tick, part if progress else None)

    import dask
    from dask.callbacks import Callback

    tasks = [dask.delayed(run_chunk, pure=True)(j, dask_key_name=f"chunk-{k}") for k, j in enumerate(jobs)]
    by_key = {f"chunk-{k}": j for k, j in enumerate(jobs)}

    class _Progress(Callback):
        def _posttask(self, key, result, dsk, state, worker_id):
            if key in by_key:
                tick(by_key[key])

    with _Progress():
        parts = list(dask.compute(*tasks, scheduler=scheduler, num_workers=max(1, workers)))
    del tasks
    return parts


def _run_in_order(jobs: list[ChunkJob], workers: int, tick: Callable[[ChunkJob], None],
                  part: Callable[[int], None] | None = None) -> list[dict]:
    """Local threads: the tasks start in frame order, `workers` at a time (one:
    in this thread, `part` told the progress within each task). The first
    failure is raised once the running tasks end; the tasks not started yet
    are not run."""
    if workers <= 1:
        parts = []
        for job in jobs:
            parts.append(run_chunk(job, on_frames=part))
            tick(job)
        return parts
    with ThreadPoolExecutor(max_workers=workers, thread_name_prefix="heaparchive-task") as pool:
        futures = [pool.submit(run_chunk, job) for job in jobs]
        try:
            parts = []
            for job, fut in zip(jobs, futures):
                parts.append(fut.result())
                tick(job)
        except BaseException:
            for fut in futures:
                fut.cancel()
            raise
    return parts


def merge(results: list[dict]) -> dict:
    """Task results in frame order; a frame measured twice (coarse and fine pass)
    is kept once (the measuring is deterministic). `decoded` (frames the decoders
    decoded) is summed. Each output array is allocated once and filled part by
    part, and the parts are released as they are copied (`results` is emptied:
    pass a copy of a list you still need): the peak stays near one copy of the
    products plus one task's part."""
    decoded = int(sum(int(np.sum(r.get("decoded", 0))) for r in results if r))
    results[:] = [r for r in results if r and len(r.get("index", ())) > 0]
    if not results:
        out = stages.concat([])
        out["decoded"] = decoded
        return out
    index = np.concatenate([r["index"] for r in results])
    order = np.argsort(index, kind="stable")
    sorted_idx = index[order]
    keep = np.concatenate([[True], np.diff(sorted_idx) > 0])
    src = order[keep]                     # position in the concatenation of each output row
    dest = np.empty(index.size, np.int64)  # output row of each concatenated row (-1: dropped duplicate)
    dest[:] = -1
    dest[src] = np.arange(src.size)
    keys = [k for k in results[0] if k not in ("decoded", "index")]
    out: dict = {"index": sorted_idx[keep]}
    for k in keys:
        first = results[0][k]
        out[k] = np.empty((src.size,) + first.shape[1:], dtype=first.dtype)
    offset = 0
    while results:
        r = results.pop(0)
        n = r["index"].size
        d = dest[offset:offset + n]
        ok = d >= 0
        for k in keys:
            out[k][d[ok]] = r[k][ok]
        offset += n
        del r
    out["decoded"] = decoded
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
        self.stream.write(f"\r{self.label}: {done}/{total} frames measured  {rate:6.0f} fps  {left:5.0f} s left ")
        if done >= total:
            self.stream.write("\n")
        self.stream.flush()

