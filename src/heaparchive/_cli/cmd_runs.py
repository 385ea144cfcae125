"""Commands on runs: ingest, process, reprocess, runs, show."""

from __future__ import annotations

import sys
import threading
from pathlib import Path
from typing import Annotated, List, Optional

import typer

from .app import app
from .common import ArchiveOpt, AtOpt, DebugOpt, JsonOpt, SchedulerOpt, emit_json, fail, guarded, table


@app.command()
@guarded
def ingest(
    video: Annotated[Path, typer.Argument(help="Video file, frame folder, HDF5 or multi-page TIFF file, or (without --meta) a folder of runs.")],
    meta: Annotated[Optional[Path], typer.Option("--meta", help="Run metadata JSON.")] = None,
    rig_log: Annotated[Optional[Path], typer.Option("--rig-log", help="Rig log (CSV or JSON Lines).")] = None,
    repair: Annotated[bool, typer.Option("--repair", help="The video is already in the archive and `heaparchive "
                                         "check` found its stored copy damaged: rewrite it from this file.")] = False,
    dataset: Annotated[Optional[str], typer.Option("--dataset", help="HDF5 file: the (n, height, width) frame dataset (default: the file's only 3-D dataset).")] = None,
    archive: ArchiveOpt = None, json_out: JsonOpt = False, debug: DebugOpt = False,
) -> None:
    """Validate a run's inputs and store them (bit-exact, sha256) in the archive as one commit."""
    from ..api.archive import open_archive

    arch = open_archive(archive, mode="w")
    if meta is None and dataset is not None:
        fail("ingest: --dataset names the frames of one HDF5 file; give it with --meta META.json", 2)
    if meta is None:
        if not video.exists():
            fail(f"ingest: {video} not found")
        if not video.is_dir():
            fail("ingest: --meta META.json is required for a single video (or give a folder of runs)", 2)

        def report(r: dict) -> None:
            if not json_out:
                line = f"{r.get('run_id') or r['stem']}: {r['status']} <- {r['source']}" + \
                    (f" ({r['error']})" if r.get("error") else "")
                typer.echo(line, err=r["status"] == "failed")
                for w in r.get("warnings") or []:
                    typer.echo(f"warning: {w}", err=True)

        res = arch.ingest_folder(video, on_run=report)
        if json_out:
            emit_json(res)
        elif not res["runs"]:
            typer.echo(f"no runs found in {video} (expected <stem>.json beside a video <stem>.mp4/.avi/...)", err=True)
        else:
            c = res["counts"]
            typer.echo(f"{c['ingested']} ingested, {c['exists']} already in the archive, {c['failed']} failed")
        raise typer.Exit(1 if res["failed"] else 0)
    res = arch.ingest(video, meta, rig_log, repair=repair, dataset=dataset)
    if json_out:
        emit_json(res.to_dict())
        return
    for w in res.warnings:
        typer.echo(f"warning: {w}", err=True)
    if res.status == "exists":
        typer.echo(f"{res.run_id} (this video is already in the archive, nothing written)")
    elif res.status == "repaired":
        typer.echo(f"{res.run_id} (stored video rewritten from {video.name} in snapshot {res.snapshot}; "
                   f"`heaparchive process {res.run_id} --force` recomputes its products)")
    else:
        typer.echo(res.run_id)


def _print_reports(reports, json_out: bool, extra: dict | None = None) -> int:
    failed = [r for r in reports if r.status == "failed"]
    suspect = [r for r in reports if ((r.summary or {}).get("quality") or {}).get("status") == "suspect"]
    if json_out:
        emit_json({"runs": [r.to_dict() for r in reports], "failed": [r.run_id for r in failed],
                   "suspect": [r.run_id for r in suspect], "n_suspect": len(suspect), **(extra or {})})
    else:
        for r in reports:
            if r.status == "failed":
                typer.echo(f"{r.run_id}: FAILED: {r.error}", err=True)
            elif r.status == "current":
                typer.echo(f"{r.run_id}: current (nothing to do)")
            else:
                s = r.summary or {}
                xc = s.get("X_c_cm")
                desc = (f"X_c={xc:.2f} cm t_c={s['t_c_s']:.2f} s theta_s={s['theta_s_deg']:.1f} deg"
                        if xc is not None else f"continuous, X_c >= {s.get('X_c_min_cm') or 0:.2f} cm")
                f_in = s.get("F_in_cm2_s")
                typer.echo(f"{r.run_id}: processed ({_work(r)}, {r.wall_s:.1f} s): "
                           f"F_in={f_in:.3f} cm2/s {desc}" if f_in is not None else f"{r.run_id}: processed")
        for r in suspect:
            flags = r.summary["quality"]["flags"]
            typer.echo(f"{r.run_id}: SUSPECT: " + "; ".join(f"{f['name']}: {f['message']}" for f in flags), err=True)
    return 1 if failed else 0


def _noting_compile(factory, json_out: bool):
    """The progress factory, saying first (when the first run starts, after every check passed) that the
    kernels compile now, when numba's cache lacks them: once per installation."""
    said = threading.Lock()

    def make(run_id: str):
        if not json_out and said.acquire(blocking=False):
            from ..pipeline.kernel_cache import modules_to_compile

            todo = modules_to_compile()
            if todo:
                typer.echo(f"compiling the measurement kernels ({len(todo)} modules; once per installation, "
                           "about 30 s; cached for every later run)", err=True)
        return factory(run_id)

    return make


#: what a run's `action` did, in words (the JSON keeps the action's name)
ACTION_WORDS = {"full": "decoded and measured", "analysis": "analysis only, stored measurements reused"}


def _work(r) -> str:
    """What processing a run did and the frames it went through, each count named (docs/user-guide.md, §3)."""
    n = r.frame_counts()
    counts = [f"{n[k]} {w}" for k, w in (("frames_in_video", "frames in the video"), ("frames_measured", "measured"),
                                         ("frames_analysed", "analysed")) if n.get(k) is not None]
    if r.frames_decoded:
        counts.append(f"{r.frames_decoded} decoded")
    return "; ".join([ACTION_WORDS.get(r.action, r.action), ", ".join(counts)]) if counts else \
        ACTION_WORDS.get(r.action, r.action)


@app.command()
@guarded
def process(
    run_ids: Annotated[Optional[List[str]], typer.Argument(help="Runs to process.")] = None,
    all_runs: Annotated[bool, typer.Option("--all", help="Process every run in the archive.")] = False,
    pipeline: Annotated[str, typer.Option("--pipeline", help="Pipeline name (standard, quick) or a .toml file.")] = "standard",
    workers: Annotated[int, typer.Option("--workers", min=1, max=256, help="Parallel workers (threads).")] = 1,
    scheduler: SchedulerOpt = None,
    force: Annotated[bool, typer.Option("--force", help="Recompute even when the products are current.")] = False,
    archive: ArchiveOpt = None, json_out: JsonOpt = False, debug: DebugOpt = False,
) -> None:
    """Run a pipeline on runs and commit the products (one commit per run)."""
    from ..api.archive import open_archive
    from ..pipeline.process import default_progress

    if not run_ids and not all_runs:
        fail("process: name RUN_ID(s) or pass --all", 2)
    if run_ids and all_runs:
        fail(f"process: name RUN_ID(s) or pass --all, not both (got {' '.join(run_ids)} and --all)", 2)
    show_progress = not json_out and sys.stderr.isatty()
    reports = open_archive(archive, mode="w").process(
        None if all_runs else list(run_ids or []), pipeline=pipeline, workers=workers, scheduler=scheduler,
        force=force, progress_factory=_noting_compile(default_progress(show_progress), json_out))
    raise typer.Exit(_print_reports(reports, json_out))


@app.command()
@guarded
def runs(
    where: Annotated[Optional[str], typer.Option("--where", help='Selection, e.g. \'mode == "fixed" and F_in_cm2_s > 1\'.')] = None,
    at: AtOpt = None, archive: ArchiveOpt = None, json_out: JsonOpt = False, debug: DebugOpt = False,
) -> None:
    """The catalog: one row per run."""
    from ..api.archive import open_archive

    rows = open_archive(archive, at=at).rows(where)
    if json_out:
        emit_json(rows)
        return
    if not rows:
        typer.echo("no runs")
        return
    typer.echo(table(rows, [("run_id", "run", 0), ("mode", "mode", 0), ("F_in_cm2_s", "F_in cm2/s", 3),
                            ("h_cm", "h cm", 2), ("h0_cm", "h0 cm", 1), ("X_c_cm", "X_c cm", 2),
                            ("t_c_s", "t_c s", 2), ("theta_s_deg", "theta_s deg", 1), ("regime", "regime", 0),
                            ("quality", "quality", 0), ("processed", "processed", 0)]))


@app.command()
@guarded
def show(
    run_id: Annotated[str, typer.Argument(help="Run id.")],
    at: AtOpt = None, archive: ArchiveOpt = None, json_out: JsonOpt = False, debug: DebugOpt = False,
) -> None:
    """One run's metadata, summary and provenance."""
    from ..api.archive import open_archive

    d = open_archive(archive, at=at).run(run_id).summary
    if json_out:
        emit_json(d)
        return
    typer.echo(f"run {d['run_id']}  ({d['mode']}-h, {d['video'].get('n_frames')} frames in the video "
               f"at {d['video'].get('fps')} fps)")
    if not d["processed"]:
        _show_unprocessed(d)
        return
    for line in _value_lines(d):
        typer.echo(line)
    for line in _trust_lines(d):
        typer.echo(line)
    p = d["provenance"]
    typer.echo(f"  pipeline      {p['pipeline']} ({(p['pipeline_sha256'] or '')[:12]}), code {p['code_version']}")
    typer.echo(f"  input sha256  {p['input_sha256']}")
    typer.echo(f"  snapshot      {p['snapshot']}")


#: the summary lines of human `show`: key, unit
SHOWN = (("F_in_cm2_s", "cm2/s"), ("h_cm", "cm"), ("h0_cm", "cm"), ("X_c_cm", "cm"), ("X_c_min_cm", "cm"),
         ("t_c_s", "s"), ("theta_s_deg", "deg"), ("regime", ""), ("n_avalanches", ""), ("t0_video_s", "s"),
         ("t_outlet_s", "s"))


def _value_lines(d: dict) -> list[str]:
    """A processed run's measured values, each with its standard error where it has one."""
    out = []
    for k, unit in SHOWN:
        v = d.get(k)
        if v is None:
            continue
        se = d.get(f"{k}_stderr")
        if isinstance(v, float):
            text = f"{v:.3f}" + (f" ± {se:.3f}" if se is not None else "")
        else:
            text = str(v)
        out.append(f"  {k:<13} {text} {unit}".rstrip())
    if d.get("t_outlet_s") is None:
        out.append(f"  {'t_outlet_s':<13} none (the toe did not reach the open end)")
    s = d.get("summary") or {}
    if s.get("frames_analysed") is not None:
        out.append(f"  frames        {s['frames_analysed']} analysed (first grains to the "
                   f"{s.get('analysis_end') or 'video end'})")
    return out


def _show_unprocessed(d: dict) -> None:
    """An ingested run not measured yet: what the metadata says, labelled as such."""
    feed = d["metadata"].get("feed", {})
    for k in ("h_cm", "h0_cm"):
        if feed.get(k) is not None:
            typer.echo(f"  {k:<13} {feed[k]} cm (nominal, from the metadata)")
    typer.echo("  not processed: no measurement yet (heaparchive process " + d["run_id"] + ")")
    typer.echo(f"  input sha256  {d['provenance']['input_sha256']}")
    typer.echo(f"  snapshot      {d['provenance']['snapshot']}")


def _trust_lines(d: dict) -> list[str]:
    """The quality status with its flags and notes, and what the calibration rests on (human `show`)."""
    out = []
    q = d.get("quality") or {}
    if q.get("status"):
        names = ", ".join(f["name"] for f in q.get("flags", [])) or "no flag"
        out.append(f"  quality       {q['status']} ({names})")
        for n in q.get("notes", []):
            out.append(f"  note          {n['name']}: {n['message']}")
    c = d.get("calibration") or {}
    if c:
        out.append(f"  calibration   {c.get('used')} (evidence: {c.get('evidence', '-')})")
        sc = c.get("scale") or {}
        if sc.get("status") == "unchecked":
            out.append("  scale         unchecked: no open end, ruler or other known length in view")
        elif sc:
            by = ", ".join(f"{ln['by']} {ln['px_per_cm']:.3f}" for ln in sc.get("lengths", []))
            out.append(f"  scale         {sc['status']}: {sc['px_per_cm_given']:g} px/cm given; {by}")
        pr = c.get("projection")
        if pr:
            out.append(f"  projection    {_projection_text(pr)}")
    return out


def _projection_text(pr: dict) -> str:
    """The grey picture measured (human `show`): luma, or the colour projection's weights."""
    if pr.get("name") != "fisher":
        return str(pr.get("name"))
    w = ", ".join(f"{n} {v:+.3f}" for n, v in zip(("Y", "Cb", "Cr"), pr["weights"]))
    return (f"colour, Fisher direction ({w}, offset {pr['offset']:+.1f}); separation {pr['fisher_ratio']:.1f} "
            f"against luma's {pr['fisher_ratio_luma']:.2f}")


@app.command()
@guarded
def reprocess(
    pipeline: Annotated[str, typer.Option("--pipeline", help="Pipeline name or .toml file.")] = "standard",
    stale_only: Annotated[bool, typer.Option("--stale-only", help="Only runs whose products are not current "
                                             "(the default; spelled out for cron lines).")] = False,
    force: Annotated[bool, typer.Option("--force", help="Recompute every run, current or not.")] = False,
    dry_run: Annotated[bool, typer.Option("--dry-run", help="Print the plan; compute and write nothing.")] = False,
    workers: Annotated[int, typer.Option("--workers", min=1, max=256)] = 1,
    scheduler: SchedulerOpt = None,
    archive: ArchiveOpt = None, json_out: JsonOpt = False, debug: DebugOpt = False,
) -> None:
    """The scheduled job: bring every run up to date, skipping runs whose products are current.

    A second reprocess started while one runs exits 0 at once saying so."""
    from ..api.archive import open_archive
    from ..pipeline.process import default_progress

    if stale_only and force:
        fail("reprocess: --stale-only and --force contradict each other", 2)
    res = open_archive(archive, mode="w").reprocess(
        pipeline=pipeline, force=force, dry_run=dry_run, workers=workers, scheduler=scheduler,
        progress_factory=_noting_compile(default_progress(not json_out and sys.stderr.isatty()), json_out))
    if json_out:
        emit_json(res.to_dict())
    elif res.dry_run:
        for p in res.plans:
            typer.echo(f"{p.run_id}: {p.action}")
        typer.echo(f"{len(res.todo)} of {len(res.plans)} runs would be recomputed")
    elif res.skipped or res.message:
        typer.echo(res.skipped or res.message)
    else:
        _print_reports(res.reports, False)
        n = res.counts()
        typer.echo(f"{n['processed']} processed, {n['current']} current, {n['failed']} failed")
    raise typer.Exit(res.exit_code)
