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

import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Callable

import numpy as np

from ..archive import catalog, layout
from ..archive.location import scratch
from ..archive.repo import Archive
from ..archive.space import is_out_of_space, message as space_message
from ..errors import HeapArchiveError, NotFoundError
from ..archive.query import catalog_entries
from . import provenance as prov
from .spec import PipelineSpec

if TYPE_CHECKING:  # the measuring code (numba, cv2, PyAV, Dask) is imported where a run is computed:
    from . import schedule as sched  # planning (`reprocess --dry-run`) does not load it


@dataclass
class RunPlan:
    run_id: str
    measure: bool
    analysis: bool
    m_key: str
    a_key: str
    forced: bool = False
    pixels: int = 0  # frames x width x height of the video (0: unknown): after its bytes, the order of a batch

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
                "frames_decoded": self.frames_decoded, **self.frame_counts()}

    def frame_counts(self) -> dict:
        """The frame counts, each named for what it counts (docs/user-guide.md, §3)."""
        return {"frames_in_video": self.timings.get("frames_in_video"),
                "frames_measured": self.timings.get("frames_measured"),
                "frames_analysed": (self.summary or {}).get("frames_analysed")}


def plan_run(root, run_id: str, spec: PipelineSpec, *, force: bool = False) -> RunPlan:
    """One run's plan, from its group."""
    return plan_entry(run_id, catalog.entry(layout.run_info(root, run_id)), spec, force=force)


def plan_entry(run_id: str, entry: dict, spec: PipelineSpec, *, force: bool = False) -> RunPlan:
    """One run's plan from its catalog entry: the keys `spec` gives against the stored ones."""
    inputs = entry[catalog.PLAN]
    meta = {k: inputs[k] for k in catalog.KEY_METADATA}
    m_key = prov.measure_key(spec, inputs["video_sha256"], meta)
    a_key = prov.analysis_key(spec, m_key, meta, inputs["rig_log_sha256"])
    stored = {"steps": {"measure": {"key": inputs["measure_key"]}, "analysis": {"key": inputs["analysis_key"]}}}
    m_stale, a_stale = (True, True) if force else prov.stale_stages(stored, m_key, a_key)
    pixels = int(entry.get("n_frames") or 0) * int(entry.get("width") or 0) * int(entry.get("height") or 0)
    return RunPlan(run_id, m_stale, a_stale, m_key, a_key, forced=force, pixels=pixels)


def plan(arch: Archive, run_ids: list[str] | None, spec: PipelineSpec, *, force: bool = False,
         root=None) -> list[RunPlan]:
    """The plans of `run_ids` (every run when None), from the catalog: no run group is opened.
    `root`: the version to plan from (default: the tip, read now)."""
    root = arch.read().root if root is None else root
    entries = catalog_entries(root)
    ids = list(entries) if not run_ids else run_ids
    for rid in ids:
        if rid not in entries:
            if not layout.has_run(root, rid):
                raise layout.no_run(root, rid)
            entries[rid] = catalog.entry(layout.run_info(root, rid))  # a group the table does not know
    return [plan_entry(rid, entries[rid], spec, force=force) for rid in ids]


def _stored_keys(g) -> tuple[str | None, str | None]:
    prov_d = dict(g["products"].attrs).get("provenance") if "products" in g else None
    steps = (prov_d or {}).get("steps", {})
    return steps.get("measure", {}).get("key"), steps.get("analysis", {}).get("key")


def _read_measure(g) -> dict:
    m = g["products/measure"]
    out = {k: np.asarray(m[k][:]) for k in m.array_keys()}
    out["_calibration"] = dict(m.attrs).get("calibration")  # None for runs measured before calibration
    return out


def compute_run(arch: Archive, run_id: str, spec: PipelineSpec, rp: RunPlan, *, workers: int = 1,
                scheduler: str | None = None, progress: sched.ProgressFn | None = None,
                spill_dir: Path | None = None, shared: bool = False) -> tuple[dict, dict, dict | None, dict]:
    """Compute products for one run (no archive writes). Returns (measure, series, summary, timings).

    With `spill_dir` (a scratch folder that outlives the commit) the space-time
    products are written there as the tasks make them (`spill.RowFile`) and
    `measure` holds those files: memory does not grow with the frame count.
    `shared`: other runs are computed at the same time (a batch): one core's worth of decoding."""
    view = arch.read()
    g = layout.run_group(view.root, run_id)
    meta = dict(g.attrs["metadata"])
    timings: dict = {}
    if not rp.measure and (_stored_keys(g)[0] != rp.m_key or "products/measure" not in g):
        rp.measure = True  # the stored measure changed since the plan: decode again
    if rp.measure:
        measure = _measure(arch, g, meta, spec, timings, workers=workers, scheduler=scheduler, progress=progress,
                           spill_dir=spill_dir, shared=shared)
    else:
        measure = _read_measure(g)
        timings["frames_decoded"] = 0
    from . import stages

    t = time.perf_counter()
    rig = layout.read_rig(g)
    series, summary = stages.analyse(measure, meta, rig, spec, fps=float(dict(g.attrs["video"])["fps"]))
    timings["analysis_s"] = time.perf_counter() - t
    summary = {"run_id": run_id, **summary}
    return measure, series, summary, timings


def _measure(arch: Archive, g, meta: dict, spec: PipelineSpec, timings: dict, *, workers: int,
             scheduler: str | None, progress: sched.ProgressFn | None, spill_dir: Path | None,
             shared: bool = False) -> dict:
    """Decode and measure the run's frames in the passes `execution.plan_execution` plans."""
    from . import run_passes, stages
    from .execution import plan_execution
    from .source import local_video

    info = layout.video_info(g)
    t = time.perf_counter()
    path = local_video(arch.location, g)
    timings["extract_s"] = time.perf_counter() - t
    t = time.perf_counter()
    ex = plan_execution(info, spec, workers=workers, scheduler=scheduler, spill_dir=spill_dir, shared=shared)
    cal = stages.calibrate_run(path, info, meta, spec)
    timings["calibration_s"] = time.perf_counter() - t
    ahead = run_passes.start_coarse_decoding(path, info, meta, spec, ex, cal)
    try:
        setup = stages.build_setup(path, info, meta, spec, cal)
        timings["setup_s"] = time.perf_counter() - t
        run = run_passes.RunPasses(path=path, info=info, setup=setup, meta=meta, spec=spec, plan=ex,
                                   progress=progress)
        out = run_passes.measure_passes(run, timings, ahead)
    finally:
        if ahead is not None:
            ahead.close()
    measure = stages.measure_products(out, info, setup)
    from ..inputs.colour import projection_entry

    measure["_calibration"] = {**cal.choice.to_dict(), "projection": projection_entry(cal.projection),
                               "check": cal.choice.quality_input()}
    timings["frames_in_video"] = int(info.n_frames)
    timings["frames_measured"] = int(len(out["index"]))
    timings["frames_decoded"] = int(out["decoded"])
    return measure


def commit_products(arch: Archive, run_id: str, spec: PipelineSpec, rp: RunPlan, *, measure: dict, series: dict,
                    summary: dict, input_snapshot: str) -> str | None:
    """Write one run's products in one commit; None when the tip already has them (another writer)."""

    from . import stages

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
                              series=stages.series_vars(series), summary=summary, provenance=p, coords={},
                              events=stages.events_vars(series),
                              measure_attrs={"calibration": measure.get("_calibration")})
        return True

    wrote = arch.write(f"process {run_id} with pipeline {spec.name}", body, command="process", run_id=run_id,
                       pipeline=spec.name, pipeline_sha256=spec.sha256, action=rp.action)
    return arch.last_commit if wrote else None


def runs_at_once(workers: int, scheduler: str | None, plans: list[RunPlan]) -> int:
    """How many runs a batch computes at the same time: with several local workers and several runs to
    decode, one run per worker, each decoding on one core (`compute_run(shared=True)`): two runs side by
    side keep both cores decoding, where one run's decoder threads leave them idle in turn. Else 1 (a
    cluster, or one run: its own tasks share the workers)."""
    n = sum(1 for rp in plans if rp.measure)
    if scheduler is not None or workers < 2 or n < 2:
        return 1
    return min(workers, n)


def process(archive, run_ids: list[str] | None, spec: PipelineSpec, *, workers: int = 1, scheduler: str | None = None,
            force: bool = False, progress_factory: Callable[[str], sched.ProgressFn | None] | None = None,
            keep_going: bool = True) -> list[RunReport]:
    """Bring the given runs (all when None) up to date with `spec`; one commit per processed run.
    Several runs with several local workers: `runs_at_once` of them at a time, the most decoding first
    (`batch_order`), each committed on its own as soon as it is done; the reports come back in the plans'
    order."""
    arch = Archive.open(archive)
    root = arch.read().root
    plans = plan(arch, run_ids, spec, force=force, root=root)
    from . import schedule

    if schedule.is_distributed(scheduler) and any(rp.measure for rp in plans):
        schedule.check_scheduler(scheduler)  # once, before any run decodes: unreachable or wrong workers refuse here
    together = runs_at_once(workers, scheduler, plans)
    commits = threading.Lock()  # one commit at a time (and `arch.last_commit` read by its writer)

    def one(rp: RunPlan) -> RunReport:
        return _process_run(arch, rp, spec, workers=1 if together > 1 else workers, scheduler=scheduler,
                            shared=together > 1, progress_factory=progress_factory, keep_going=keep_going,
                            commits=commits)

    if together <= 1:
        return [one(rp) for rp in plans]
    from concurrent.futures import ThreadPoolExecutor, as_completed

    order = batch_order(plans, {rp.run_id: layout.video_bytes(layout.run_group(root, rp.run_id))
                                for rp in plans if rp.measure})
    pool = ThreadPoolExecutor(max_workers=together, thread_name_prefix="heaparchive-run")
    try:
        futures = {pool.submit(one, plans[i]): i for i in order}
        reports: list[RunReport | None] = [None] * len(plans)
        for fut in as_completed(futures):  # as they finish: a failure (not keep_going) is seen at once
            reports[futures[fut]] = fut.result()
        return reports
    except BaseException:  # Ctrl-C, or a failure without keep_going: no new run starts; those under way
        pool.shutdown(wait=True, cancel_futures=True)  # finish and commit on their own, as one at a time would
        raise
    finally:
        pool.shutdown(wait=True)


def batch_order(plans: list[RunPlan], video_bytes: dict[str, int]) -> list[int]:
    """The order a batch starts its runs in: the runs to decode first, the most decoding first, so that
    the last to finish are short ones (two slots, one long run started last would leave a core idle
    at the end). Decoding follows the bitstream more than the pixels: a lossless FFV1 run of 1278
    640x480 frames (224 MB) decodes in twice the time of an MPEG-4 one of 9000 (57 MB), so the stored
    video's bytes first, then the frames x pixels."""
    return sorted(range(len(plans)), key=lambda i: (not plans[i].measure, -video_bytes.get(plans[i].run_id, 0),
                                                   -plans[i].pixels))


def _process_run(arch: Archive, rp: RunPlan, spec: PipelineSpec, *, workers: int, scheduler: str | None,
                 shared: bool, progress_factory, keep_going: bool, commits: threading.Lock) -> RunReport:
    """Compute and commit one run; a failure becomes a failed report (unless not `keep_going`)."""
    if not rp.analysis:
        return RunReport(rp.run_id, "current", "current")
    t0 = time.perf_counter()
    try:
        snap = arch.head()
        progress = progress_factory(rp.run_id) if progress_factory else None
        # a scratch folder in the cache holds the spilled space-time products until the
        # commit; removed after it (or, after a kill, by the next scratch user)
        with scratch(arch.location) as tmp:
            measure, series, summary, timings = compute_run(arch, rp.run_id, spec, rp, workers=workers,
                                                            scheduler=scheduler, progress=progress, spill_dir=tmp,
                                                            shared=shared)
            t = time.perf_counter()
            with commits:
                sid = commit_products(arch, rp.run_id, spec, rp, measure=measure, series=series,
                                      summary=summary, input_snapshot=snap)
            timings["commit_s"] = time.perf_counter() - t
            del measure
        if sid is None:  # another writer committed the same products meanwhile
            return RunReport(rp.run_id, "current", "current", summary, None, None, time.perf_counter() - t0,
                             timings.get("frames_decoded", 0), timings)
        return RunReport(rp.run_id, "processed", rp.action, summary, sid, None, time.perf_counter() - t0,
                         timings.get("frames_decoded", 0), timings)
    except Exception as e:  # a failed run is named and the others go on (KeyboardInterrupt is not caught)
        if not keep_going:
            raise
        msg = str(e) if isinstance(e, HeapArchiveError) else f"{type(e).__name__}: {e}"
        if not isinstance(e, HeapArchiveError) and is_out_of_space(e):  # a spill file, in the cache
            msg = space_message(f"process {rp.run_id}", arch.location.cache_dir)
        return RunReport(rp.run_id, "failed", rp.action, None, None, msg, time.perf_counter() - t0)


def default_progress(enabled: bool) -> Callable[[str], sched.ProgressFn | None]:
    def make(run_id: str):
        if not enabled:
            return None
        from . import schedule as sched

        return sched.ProgressPrinter(f"process {run_id}", sys.stderr)

    return make
