"""Carrying out a run's decode passes as its `execution.ExecutionPlan` says.

Without a coarse pass: one full-rate pass. With one: the coarse pass (its
frames possibly decoded while the background model was built), then the
full-rate pass it plans (`passes.fine_indices`), and with coarse-to-fine the
widening of the transition window until the transition is trusted. A pass
that stops itself at the open end keeps the frames up to where its rule
fires in the merged frames (`_trim_at_stop`).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from ..inputs.video import VideoInfo
from . import passes
from . import schedule as sched
from . import stages, tasks
from .decode_ahead import DecodeAhead
from .decoder_tuning import DecoderTuner
from .execution import ONE_WORKER_DECODER_THREADS, ExecutionPlan
from .spec import PipelineSpec
from .spill import RowFile


@dataclass(frozen=True)
class RunPasses:
    """What every pass of one run reads."""

    path: Path
    info: VideoInfo
    setup: stages.MeasureSetup
    meta: dict
    spec: PipelineSpec
    plan: ExecutionPlan
    progress: sched.ProgressFn | None = None

    @property
    def length_cm(self) -> float:
        return float(self.meta["cell"]["length_cm"])


def start_coarse_decoding(path: Path, info: VideoInfo, meta: dict, spec: PipelineSpec,
                          plan: ExecutionPlan, cal: stages.RunCalibration | None = None) -> DecodeAhead | None:
    """The coarse pass's frames decoded from now on, while the background model is
    built (None: the plan decodes nothing ahead). Close it when done."""
    if plan.prefetch_depth <= 0:
        return None
    crop, _ = stages.decode_crop(info, meta, spec, cal)
    return tasks.start_decoding(path, info, plan.coarse.indices, crop=crop, threads=plan.prefetch_threads,
                                keyframes_only=plan.coarse.keyframes_only, depth=plan.prefetch_depth,
                                colour=cal.projection if cal is not None else None)


def measure_passes(run: RunPasses, timings: dict, coarse_ahead: DecodeAhead | None = None) -> dict:
    """Every pass of the run: the merged per-frame results (and the spill files of
    the space-time rows). `coarse_ahead`: the coarse frames already being decoded."""
    if run.plan.coarse is None:
        return _full_rate_pass(run, timings)
    return _coarse_then_fine(run, timings, coarse_ahead)


def _full_rate_pass(run: RunPasses, timings: dict) -> dict:
    """No coarse pass: every stride-th frame."""
    plan = run.plan
    fine = np.arange(0, run.info.n_frames, run.spec.decode.stride, dtype=np.int64)
    files = _spill_files(fine.size, run) if plan.spill_dir is not None else None
    watch = _open_end_watch(run)
    tuner = _tuner(plan, fine.size)
    jobs = _jobs(run, fine, spill=files, rows=np.arange(fine.size) if files else None, stop=watch, tuner=tuner)
    out = sched.run_jobs(jobs, workers=plan.workers, scheduler=plan.scheduler, progress=run.progress)
    _tuner_timings(tuner, timings)
    if watch is not None:
        out, files = _trim_at_stop(out, files, fine, watch.rule, timings)
    return {**out, **(files or {})}


def _coarse_then_fine(run: RunPasses, timings: dict, coarse_ahead: DecodeAhead | None) -> dict:
    """The coarse pass, then the full-rate frames it plans (widened until trusted with coarse-to-fine)."""
    plan = run.plan
    t = time.perf_counter()
    coarse = _coarse_pass(run, coarse_ahead)
    timings["coarse_s"] = time.perf_counter() - t
    t0v, tcv = _coarse_hints(run, coarse) if plan.coarse_to_fine else (None, None)
    fine, stop = passes.fine_indices(run.info, run.spec.decode, coarse, run.length_cm, tcv, t0v)
    if not plan.coarse.head:  # (a head's samples stay in the full-rate frames: their stop rule needs them all)
        fine = np.setdiff1d(fine, coarse["index"])
    timings["coarse_frames"] = int(coarse["index"].size)
    # coarse samples past the open end add nothing the analysis keeps
    coarse = {k: (v if k == "decoded" else v[coarse["index"] < stop]) for k, v in coarse.items()}
    files, rows = _spill_with_coarse_rows(run, coarse, fine)
    watch = _open_end_watch(run)
    tuner = _tuner(plan, fine.size)
    fine_jobs = _jobs(run, fine, spill=files, rows=rows, stop=watch, tuner=tuner)
    parts = [coarse, *sched.run_job_parts(fine_jobs, workers=plan.workers, scheduler=plan.scheduler,
                                          progress=run.progress)]
    _tuner_timings(tuner, timings)
    del coarse
    if plan.coarse_to_fine:
        _widen_until_trusted(run, parts, t0v, stop, timings)
    out = sched.merge(parts)
    if watch is not None:
        out, files = _trim_at_stop(out, files, fine, watch.rule, timings)
    return {**out, **(files or {})}


def _coarse_pass(run: RunPasses, ahead: DecodeAhead | None) -> dict:
    """The coarse pass's merged results; a head-only pass stops at the first sand."""
    plan, cp = run.plan, run.plan.coarse
    head = tasks.StopWatch(passes.sand_rule()) if cp.head else None
    if ahead is not None:  # one task, the frames being decoded since the setup
        job = tasks.ChunkJob(path=str(run.path), info=run.info, indices=cp.indices, setup=run.setup,
                             decoder=plan.coarse_decoder, outputs=plan.outputs, stop=head, batch=plan.coarse_batch)
        return sched.merge([tasks.run_chunk(job, ahead)])
    # a head-only pass runs as one task in order: it stops at the first sand
    jobs = tasks.chunk_jobs(run.path, run.info, run.setup, cp.indices,
                            chunk_frames=cp.indices.size if cp.head else plan.chunk_frames(cp.indices.size),
                            decoder=plan.coarse_decoder, outputs=plan.outputs, stop=head, batch=plan.coarse_batch)
    return sched.run_jobs(jobs, workers=1 if cp.head else plan.workers, scheduler=None if cp.head else plan.scheduler)


def _coarse_hints(run: RunPasses, coarse: dict) -> tuple[float | None, float | None]:
    """Video times of t0 and of the transition as the coarse samples show them.

    Coarse samples often miss the first plateaus (a 1-2 s staircase hides between
    samples 1/3-1 s apart): the first avalanche-like drop of the slope is the earlier hint."""
    cm = stages.measure_products(coarse, run.info, run.setup)
    t0v, tcv = stages.coarse_events(cm, run.meta, run.spec)
    onset = passes.slope_drop_onset(cm["t_video_s"], cm["theta"])
    if onset is not None and (tcv is None or onset < tcv):
        tcv = onset
    return t0v, tcv


def _spill_with_coarse_rows(run: RunPasses, coarse: dict, fine: np.ndarray) -> tuple[dict | None, np.ndarray | None]:
    """Spill files for the coarse and full-rate frames, with the coarse rows moved
    into them now, and the rows of the full-rate frames. (None, None) when the rows
    stay in memory, or with coarse-to-fine (its frames are not all known yet)."""
    if run.plan.spill_dir is None or run.plan.coarse_to_fine:
        return None, None
    final = np.union1d(coarse["index"], fine)
    files = _spill_files(final.size, run)
    crow = np.searchsorted(final, coarse["index"])
    for name, rf in files.items():
        rf.write_rows(crow, coarse.pop(name))
    return files, np.searchsorted(final, fine)


def _widen_until_trusted(run: RunPasses, parts: list, t0v: float | None, stop: int, timings: dict) -> None:
    """Coarse-to-fine: analyse the merged series; while its transition is not
    surrounded by full-rate frames, decode more before it (appended to `parts`)."""
    info, plan = run.info, run.plan
    spacing = passes.coarse_spacing_s(info, parts[0]["index"])
    start = int(np.searchsorted(info.t_video_s, t0v)) if t0v is not None else 0
    widened = 0
    for attempt in range(passes.MAX_WIDEN):
        merged = sched.merge(list(parts))
        _, tcv = stages.coarse_events(stages.measure_products(merged, info, run.setup), run.meta, run.spec)
        extra = passes.widen_transition_window(info, run.spec.decode, merged["index"], tcv, start=start, stop=stop,
                                               spacing_s=spacing, attempt=attempt)
        del merged
        if extra.size == 0:
            break
        widened += int(extra.size)
        parts.extend(sched.run_job_parts(_jobs(run, extra), workers=plan.workers, scheduler=plan.scheduler))
    timings["widened_frames"] = widened


def _jobs(run: RunPasses, indices: np.ndarray, *, spill: dict | None = None, rows: np.ndarray | None = None,
          stop: tasks.StopWatch | None = None, tuner: DecoderTuner | None = None) -> list[tasks.ChunkJob]:
    """The tasks of a full-rate pass over `indices`, sized and set up as the plan says."""
    plan = run.plan
    return tasks.chunk_jobs(run.path, run.info, run.setup, indices, chunk_frames=plan.chunk_frames(indices.size),
                            decoder=replace(plan.decoder, tuner=tuner), outputs=replace(plan.outputs, spill=spill),
                            rows=rows, stop=stop)


def _open_end_watch(run: RunPasses) -> tasks.StopWatch | None:
    """The stop at the open end shared by a streaming pass's tasks (None: not streaming)."""
    if not run.plan.streaming:
        return None
    return tasks.StopWatch(passes.open_end_rule(run.info, run.spec.decode, run.length_cm))


def _tuner(plan: ExecutionPlan, n_frames: int) -> DecoderTuner | None:
    """A long pass of one worker's single decoder: its first tasks try both
    decoder thread counts (`decoder_tuning`)."""
    return DecoderTuner((ONE_WORKER_DECODER_THREADS, 1)) if plan.tunes(n_frames) else None


def _tuner_timings(tuner: DecoderTuner | None, timings: dict) -> None:
    if tuner is not None:
        timings.update({k: v for k, v in tuner.report().items() if v is not None})
        timings["decoder_threads"] = tuner.threads(None)


def _trim_at_stop(out: dict, files: dict | None, fine: np.ndarray, rule: passes.StopRule,
                  timings: dict) -> tuple[dict, dict | None]:
    """A pass that stopped itself: keep the frames up to where `rule` fires in
    the merged full-rate frames (the same frames whatever the task split or
    the worker count), drop what tasks measured past it."""
    idx = out["index"]
    in_fine = np.isin(idx, fine)
    last = passes.stop_frame(idx[in_fine], out["X"][in_fine], out["area"][in_fine], rule)
    keep_n = int(np.searchsorted(idx, last, side="right")) if last is not None else idx.size
    wanted = np.union1d(idx[~in_fine], fine)
    expect = wanted[wanted <= last] if last is not None else wanted
    if not np.array_equal(idx[:keep_n], expect):
        raise RuntimeError(f"stopped pass: measured {keep_n} frames up to the open end, expected {expect.size}")
    timings["stopped_at_frame"] = int(last) if last is not None else -1
    out = {k: (v if k == "decoded" else v[:keep_n]) for k, v in out.items()}
    if files:
        for rf in files.values():
            rf.truncate(keep_n)
    return out, files


def _spill_files(n: int, run: RunPasses) -> dict:
    """RowFiles for the space-time products of n frames in the plan's spill folder."""
    ny, nx = run.setup.bg.ref.shape
    directory = str(run.plan.spill_dir)
    files = {}
    if run.plan.outputs.keep_surface:
        files["surface"] = RowFile(n, (nx,), np.float32, directory=directory)
    if run.plan.outputs.keep_wall:
        files["wall_line"] = RowFile(n, (ny,), np.uint8, directory=directory)
    return files
