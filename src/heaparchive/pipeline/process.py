"""Process runs: plan what is stale, compute it, commit products per run.

For each run: compute the provenance keys, compare with the stored ones, and
run only the stale stages (measure = the decode pass; analysis = transition,
series, summary). Computation happens outside the archive lock; the products
of one run are written in one commit under it, on the tip of main.

Other writers may commit between our plan and our commit (another `process`
of the same run, with the same or another pipeline). So a reused measure
group is checked against its key when it is read, and at commit time the
stored keys on the tip decide: products another writer already made current
are not written again, and a measure group that changed meanwhile is replaced
by the one our series were computed from, so products and provenance always
agree.
"""

from __future__ import annotations

import os
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from ..archive import layout
from ..archive.location import scratch
from ..archive.repo import Archive
from ..errors import HeapArchiveError, NotFoundError
from ..inputs.video import VideoInfo, is_intra
from . import decoder_tuning
from . import tasks as fr
from . import stages
from . import passes
from . import provenance as prov
from . import schedule as sched
from .decoder_tuning import DecoderTuner
from .source import local_video
from .spill import RowFile
from .spec import PipelineSpec


@dataclass
class RunPlan:
    run_id: str
    measure: bool
    analysis: bool
    m_key: str
    a_key: str
    forced: bool = False

    @property
    def action(self) -> str:
        return "full" if self.measure else ("analysis" if self.analysis else "current")


@dataclass
class RunReport:
    run_id: str
    status: str  # processed | current | failed
    action: str
    summary: dict | None = None
    snapshot: str | None = None
    error: str | None = None
    wall_s: float = 0.0
    frames_decoded: int = 0
    timings: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        return {"run_id": self.run_id, "status": self.status, "action": self.action, "summary": self.summary,
                "snapshot": self.snapshot, "error": self.error, "wall_s": round(self.wall_s, 3),
                "frames_decoded": self.frames_decoded}


def plan_run(root, run_id: str, spec: PipelineSpec, *, force: bool = False) -> RunPlan:
    g = layout.run_group(root, run_id)
    meta = dict(g.attrs["metadata"])
    ingest = dict(g.attrs["ingest"])
    m_key = prov.measure_key(spec, ingest["video_sha256"], meta)
    a_key = prov.analysis_key(spec, m_key, meta, ingest.get("rig_log_sha256"))
    stored = dict(g["products"].attrs).get("provenance") if "products" in g else None
    m_stale, a_stale = (True, True) if force else prov.stale_stages(stored, m_key, a_key)
    return RunPlan(run_id, m_stale, a_stale, m_key, a_key, forced=force)


def plan(arch: Archive, run_ids: list[str] | None, spec: PipelineSpec, *, force: bool = False) -> list[RunPlan]:
    root = arch.read().root
    ids = layout.run_ids(root) if not run_ids else run_ids
    for rid in ids:
        if not layout.has_run(root, rid):
            raise NotFoundError(f"no run {rid!r} in the archive")
    return [plan_run(root, rid, spec, force=force) for rid in ids]


def _stored_keys(g) -> tuple[str | None, str | None]:
    prov_d = dict(g["products"].attrs).get("provenance") if "products" in g else None
    steps = (prov_d or {}).get("steps", {})
    return steps.get("measure", {}).get("key"), steps.get("analysis", {}).get("key")


def _read_measure(g) -> dict:
    m = g["products/measure"]
    return {k: np.asarray(m[k][:]) for k in m.array_keys()}


def compute_run(arch: Archive, run_id: str, spec: PipelineSpec, rp: RunPlan, *, workers: int = 1,
                scheduler: str | None = None, progress: sched.ProgressFn | None = None,
                spill_dir: Path | None = None) -> tuple[dict, dict, dict | None, dict]:
    """Compute products for one run (no archive writes). Returns (measure, series, summary, timings).

    With `spill_dir` (a scratch folder that outlives the commit) the space-time
    products are written there as the tasks make them (`spill.RowFile`) and
    `measure` holds those files: memory does not grow with the frame count."""
    view = arch.read()
    g = layout.run_group(view.root, run_id)
    meta = dict(g.attrs["metadata"])
    timings: dict = {}
    if not rp.measure and (_stored_keys(g)[0] != rp.m_key or "products/measure" not in g):
        rp.measure = True  # the stored measure changed since the plan: decode again
    if rp.measure:
        info = layout.video_info(g)
        t = time.perf_counter()
        path = local_video(arch.location, g)
        timings["extract_s"] = time.perf_counter() - t
        t = time.perf_counter()
        cp = passes.coarse_plan(info, spec.decode, streaming=_shared_stop(scheduler))
        ahead = None
        single = _one_worker(workers, scheduler)
        if cp is not None and _shared_stop(scheduler) and (single or cp.head
                                                           or _prefetch_depth(info, cp) >= cp.indices.size):
            # the coarse pass starts decoding while the background model is built, on the core the
            # setup leaves (several workers: only a pass that fits, the rest is theirs to share;
            # a head-only pass stops at the first sand, so little is decoded ahead of it)
            crop, _ = stages.decode_crop(info, meta, spec)
            ahead = fr.start_decoding(path, info, cp.indices, crop=crop,
                                      threads=ONE_WORKER_DECODER_THREADS if single else 1,
                                      keyframes_only=cp.keyframes_only, depth=_prefetch_depth(info, cp))
        try:
            setup = stages.build_setup(path, info, meta, spec)
            timings["setup_s"] = time.perf_counter() - t
            out = _measure_passes(path, info, setup, meta, spec, cp, workers, scheduler, progress, timings,
                                  spill_dir, ahead)
        finally:
            if ahead is not None:
                ahead.close()
        measure = stages.measure_products(out, info, setup)
        timings["frames_measured"] = int(len(out["index"]))
        timings["frames_decoded"] = int(out["decoded"])
    else:
        measure = _read_measure(g)
        timings["frames_decoded"] = 0
    t = time.perf_counter()
    rig = layout.read_rig(g)
    series, summary = stages.analyse(measure, meta, rig, spec)
    timings["analysis_s"] = time.perf_counter() - t
    summary = {"run_id": run_id, **summary}
    return measure, series, summary, timings


#: keyframes measured at a time by a head-only coarse pass (it stops at the first sand)
HEAD_BATCH = 4

#: decoded frames the coarse pass may hold while the background model is built
PREFETCH_BYTES = 64 * 2**20


def _prefetch_depth(info: VideoInfo, cp: passes.CoarsePlan) -> int:
    """How far the coarse pass decodes ahead during the setup: the whole pass when
    its frames fit in PREFETCH_BYTES (a decoded 4:2:0 frame holds ~1.5 bytes per
    pixel), at least two batches; a head-only pass stops early, so 2."""
    if cp.head:
        return 2
    per_frame = max(1.0, 1.5 * info.width * info.height)
    return int(min(cp.indices.size, max(2 * fr.BATCH, PREFETCH_BYTES // per_frame)))

#: FFmpeg threads of the decoder with one worker (0: FFmpeg's choice); several workers decode single-threaded
ONE_WORKER_DECODER_THREADS = 0

#: one worker, all-intra video: decoder threads taking alternate blocks of frames (`decode_ahead`);
#: one on a single core, where a second would only take turns with the first and the measuring
INTRA_DECODERS = max(1, min(2, os.cpu_count() or 1))


def _one_worker(workers: int, scheduler: str | None) -> bool:
    """One local worker: tasks run one at a time, each decoding ahead in a helper thread."""
    return workers <= 1 and not scheduler


def _shared_stop(scheduler: str | None) -> bool:
    """The tasks run as threads of this process, so they can share a `tasks.StopWatch`."""
    return scheduler in (None, "sync", "threads")


def _measure_passes(path, info: VideoInfo, setup, meta: dict, spec: PipelineSpec, cp: passes.CoarsePlan | None,
                    workers: int, scheduler: str | None, progress, timings: dict, spill_dir: Path | None = None,
                    coarse_ahead: fr.DecodeAhead | None = None) -> dict:
    """Coarse pass `cp` (when a skip strategy is on), then the full-rate pass it plans.
    `coarse_ahead`: the coarse frames already being decoded (started before the setup)."""
    d = spec.decode
    # one worker: the decoder runs in a helper thread that overlaps with measuring
    # (frames.DecodeAhead), FFmpeg's own frame threads (threads=0: FFmpeg's choice) use
    # the CPU the measuring leaves, and after the decoder trials the pass is one task
    # when its space-time rows go to files or there are none (each task boundary
    # idles the decoder while the last batches are measured and the next task opens
    # and seeks: 1024-frame tasks were 5 % slower over 9000 frames, timed by hand;
    # progress is reported within the task); on all-intra video, INTRA_DECODERS
    # single-threaded decoders take alternate blocks instead. Several local workers:
    # each task decodes single-threaded in its own thread, in tasks big enough that
    # seeking costs little (two per worker per pass)
    single = _one_worker(workers, scheduler)
    local = not (scheduler and "://" in scheduler)
    split = single and is_intra(info) and INTRA_DECODERS > 1
    tune = single and not split  # the decoder trials choose FFmpeg's threads or none
    keep = dict(keep_surface=spec.products.surface, keep_wall=spec.products.wall_line,
                decoder_threads=ONE_WORKER_DECODER_THREADS if tune else 1, decode_ahead=single,
                decoders=INTRA_DECODERS if split else 1)

    # the space-time products go to files as the tasks make them (memory stays flat),
    # unless a distributed cluster's workers do not share this machine's disk
    spill = spill_dir is not None and (spec.products.surface or spec.products.wall_line) and local
    # kept in memory instead, a one-task pass would hold them twice (its batches, then their concatenation)
    rows_in_memory = (spec.products.surface or spec.products.wall_line) and not spill

    def chunk(n: int) -> int:
        if single:
            return max(d.chunk_frames, 1024 if rows_in_memory else n)
        return max(d.chunk_frames, -(-n // (2 * max(1, workers)))) if local else d.chunk_frames
    length = float(meta["cell"]["length_cm"])
    streaming = (_shared_stop(scheduler) and d.stop_at_open_end and d.coarse_stride <= 0
                 and not is_intra(info) and (cp is None or cp.head))
    if cp is None:
        fine = np.arange(0, info.n_frames, d.stride, dtype=np.int64)
        files = _spill_files(fine.size, setup, spec, spill_dir) if spill else None
        watch = fr.StopWatch(passes.open_end_rule(info, d, length)) if streaming else None
        tuner = _tuner(tune, fine.size)
        out = sched.run_jobs(fr.chunk_jobs(path, info, setup, fine, chunk_frames=chunk(fine.size), spill=files,
                                        rows=np.arange(fine.size) if files else None, stop=watch, tuner=tuner,
                                        **keep),
                          workers=workers, scheduler=scheduler, progress=progress)
        _tuner_timings(tuner, timings)
        if watch is not None:
            out, files = _trim_at_stop(out, files, fine, watch.rule, timings)
        return {**out, **(files or {})}
    t = time.perf_counter()
    head = fr.StopWatch(passes.sand_rule()) if cp.head else None
    batch = HEAD_BATCH if cp.head else fr.BATCH
    if coarse_ahead is not None:  # one task, the frames the caller started decoding
        job = fr.ChunkJob(str(path), info, cp.indices, setup, keep["keep_surface"], keep["keep_wall"],
                          keep["decoder_threads"], cp.keyframes_only, stop=head, batch=batch)
        coarse = sched.merge([fr.run_chunk(job, coarse_ahead)])
    else:
        # a head-only pass runs as one task in order: it stops at the first sand
        coarse = sched.run_jobs(fr.chunk_jobs(path, info, setup, cp.indices,
                                           chunk_frames=cp.indices.size if cp.head else chunk(cp.indices.size),
                                           keyframes_only=cp.keyframes_only, stop=head, batch=batch, **keep),
                             workers=1 if cp.head else workers, scheduler=None if cp.head else scheduler)
    timings["coarse_s"] = time.perf_counter() - t
    t0v = tcv = None
    if d.coarse_stride > 0:
        cm = stages.measure_products(coarse, info, setup)
        t0v, tcv = stages.coarse_events(cm, meta, spec)
        # coarse samples often miss the first plateaus (a 1-2 s staircase hides between
        # samples 1/3-1 s apart): the first avalanche-like drop of the slope is the earlier hint
        onset = passes.slope_drop_onset(cm["t_video_s"], cm["theta"])
        if onset is not None and (tcv is None or onset < tcv):
            tcv = onset
        del cm
    fine, stop = passes.fine_indices(info, d, coarse, length, tcv, t0v)
    if not cp.head:  # (a head's samples stay in the full-rate frames: their stop rule needs them all)
        fine = np.setdiff1d(fine, coarse["index"])
    timings["coarse_frames"] = int(coarse["index"].size)
    # coarse samples past the open end add nothing the analysis keeps
    coarse = {k: (v if k == "decoded" else v[coarse["index"] < stop]) for k, v in coarse.items()}
    files = rows = None
    if spill and d.coarse_stride <= 0:  # every frame to measure is known now: rows can be assigned
        final = np.union1d(coarse["index"], fine)
        files = _spill_files(final.size, setup, spec, spill_dir)
        crow = np.searchsorted(final, coarse["index"])
        for name, rf in files.items():
            rf.write_rows(crow, coarse.pop(name))
        rows = np.searchsorted(final, fine)
    watch = fr.StopWatch(passes.open_end_rule(info, d, length)) if streaming else None
    tuner = _tuner(tune, fine.size)
    fine_jobs = fr.chunk_jobs(path, info, setup, fine, chunk_frames=chunk(fine.size), spill=files, rows=rows,
                              stop=watch, tuner=tuner, **keep)
    parts = [coarse, *sched.run_job_parts(fine_jobs, workers=workers, scheduler=scheduler, progress=progress)]
    _tuner_timings(tuner, timings)
    del coarse
    if d.coarse_stride > 0:
        _widen_until_trusted(parts, path, info, setup, meta, spec, t0v, stop, chunk, keep, workers, scheduler,
                             timings)
    out = sched.merge(parts)
    if watch is not None:
        out, files = _trim_at_stop(out, files, fine, watch.rule, timings)
    return {**out, **(files or {})}


def _tuner(tune: bool, n_frames: int) -> DecoderTuner | None:
    """A long pass of one worker's single decoder (`tune`): its first tasks try both
    decoder thread counts (`decoder_tuning`)."""
    if tune and n_frames >= decoder_tuning.MIN_FRAMES:
        return DecoderTuner((ONE_WORKER_DECODER_THREADS, 1))
    return None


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


def _spill_files(n: int, setup, spec: PipelineSpec, directory: Path) -> dict:
    """RowFiles for the space-time products of n frames in `directory`."""
    ny, nx = setup.bg.ref.shape
    files = {}
    if spec.products.surface:
        files["surface"] = RowFile(n, (nx,), np.float32, directory=str(directory))
    if spec.products.wall_line:
        files["wall_line"] = RowFile(n, (ny,), np.uint8, directory=str(directory))
    return files


def _widen_until_trusted(parts: list, path, info: VideoInfo, setup, meta: dict, spec: PipelineSpec, t0v, stop: int,
                         chunk: Callable[[int], int], keep: dict, workers: int, scheduler, timings: dict) -> None:
    """Coarse-to-fine: analyse the merged series; while its transition is not
    surrounded by full-rate frames, decode more before it (appended to `parts`)."""
    d = spec.decode
    spacing = passes.coarse_spacing_s(info, parts[0]["index"])
    start = int(np.searchsorted(info.t_video_s, t0v)) if t0v is not None else 0
    widened = 0
    for attempt in range(passes.MAX_WIDEN):
        merged = sched.merge(list(parts))
        _, tcv = stages.coarse_events(stages.measure_products(merged, info, setup), meta, spec)
        extra = passes.widen_transition_window(info, d, merged["index"], tcv, start, stop, spacing, attempt)
        del merged
        if extra.size == 0:
            break
        widened += int(extra.size)
        parts.extend(sched.run_job_parts(fr.chunk_jobs(path, info, setup, extra, chunk_frames=chunk(extra.size),
                                                       **keep), workers=workers, scheduler=scheduler))
    timings["widened_frames"] = widened


def commit_products(arch: Archive, run_id: str, spec: PipelineSpec, rp: RunPlan, measure: dict, series: dict,
                    summary: dict, input_snapshot: str) -> str | None:
    """Write one run's products in one commit; None when the tip already has them (another writer)."""

    def body(root) -> bool:
        g = layout.run_group(root, run_id)
        m_tip, a_tip = _stored_keys(g)
        if not rp.forced and (m_tip, a_tip) == (rp.m_key, rp.a_key):
            return False
        write_measure = rp.measure or m_tip != rp.m_key or "products/measure" not in g
        sha = g.attrs["ingest"]["video_sha256"]
        p = prov.build(spec, input_sha256=sha, m_key=rp.m_key, a_key=rp.a_key, input_snapshot=input_snapshot,
                       measure_reused=not write_measure)
        layout.write_products(g, measure=stages.measure_vars(measure) if write_measure else None,
                              series=stages.series_vars(series), summary=summary, provenance=p, coords={})
        return True

    wrote = arch.write(f"process {run_id} with pipeline {spec.name}", body, command="process", run_id=run_id,
                       pipeline=spec.name, pipeline_sha256=spec.sha256, action=rp.action)
    return arch.last_commit if wrote else None


def process(archive, run_ids: list[str] | None, spec: PipelineSpec, *, workers: int = 1, scheduler: str | None = None,
            force: bool = False, progress_factory: Callable[[str], sched.ProgressFn | None] | None = None,
            keep_going: bool = True) -> list[RunReport]:
    """Bring the given runs (all when None) up to date with `spec`; one commit per processed run."""
    arch = Archive.open(archive)
    plans = plan(arch, run_ids, spec, force=force)
    reports = []
    for rp in plans:
        if not rp.analysis:
            reports.append(RunReport(rp.run_id, "current", "current"))
            continue
        t0 = time.perf_counter()
        try:
            snap = arch.head()
            progress = progress_factory(rp.run_id) if progress_factory else None
            # a scratch folder in the cache holds the spilled space-time products until the
            # commit; removed after it (or, after a kill, by the next scratch user)
            with scratch(arch.location) as tmp:
                measure, series, summary, timings = compute_run(arch, rp.run_id, spec, rp, workers=workers,
                                                                scheduler=scheduler, progress=progress, spill_dir=tmp)
                sid = commit_products(arch, rp.run_id, spec, rp, measure, series, summary, snap)
                del measure
            if sid is None:  # another writer committed the same products meanwhile
                reports.append(RunReport(rp.run_id, "current", "current", summary, None, None,
                                         time.perf_counter() - t0, timings.get("frames_decoded", 0), timings))
                continue
            reports.append(RunReport(rp.run_id, "processed", rp.action, summary, sid, None,
                                     time.perf_counter() - t0, timings.get("frames_decoded", 0), timings))
        except Exception as e:  # a failed run is named and the others go on (KeyboardInterrupt is not caught)
            if not keep_going:
                raise
            msg = str(e) if isinstance(e, HeapArchiveError) else f"{type(e).__name__}: {e}"
            reports.append(RunReport(rp.run_id, "failed", rp.action, None, None, msg, time.perf_counter() - t0))
    return reports


def default_progress(enabled: bool) -> Callable[[str], sched.ProgressFn | None]:
    def make(run_id: str):
        if not enabled:
            return None
        return sched.ProgressPrinter(f"process {run_id}", sys.stderr)

    return make
