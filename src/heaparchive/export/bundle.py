"""The export bundle: select runs at a version, write them in one format, describe everything.

    OUTDIR/
      manifest.json        every other file with size and sha256; archive snapshot and tags,
                           code version, command, each run's summary and provenance
      SHA256SUMS           the same checksums, for `sha256sum -c SHA256SUMS`
      README.txt           what each file holds, units, how to open and how to cite
      schemas/*.json       the JSON Schemas of the inputs (run metadata, rig log, pipeline)
      summary.nc | summary.csv | summary.zarr/           one row per run
      runs/<run_id>.nc | runs/<run_id>.csv + .json | runs/<run_id>.zarr/
      raw/<run_id>/...     with `with_raw`: the inputs exactly as ingested
      report/index.html    with `with_report`: the browsable HTML report of the exported runs

The bundle is built in a hidden temporary folder next to OUTDIR and renamed into
place only when complete, so a failure (or an interrupt) never leaves a partial
bundle at OUTDIR. `export_bundle` is the one call the CLI makes.
"""

from __future__ import annotations

import datetime as dt
import hashlib
import os
import shlex
import shutil
import tempfile
import textwrap
from dataclasses import dataclass, field
from pathlib import Path

from .. import __version__
from .._json import dumps
from ..archive import layout
from ..archive.space import translated
from ..definitions import SERIES_VARS, SUMMARY_VARS
from ..errors import InputError
from ..outputs import check_outdir as check_outdir_of, place_outdir
from . import cf
from .dataset import Context, not_processed_reason, run_dataset, summary_dataset
from .formats import FORMATS, WRITERS
from .writer import Writer
from .names import check_run_id, run_id_problem
from .raw import write_raw
from .._progress import ProgressFn, noop
from .._staging import staging_dir

MANIFEST = "manifest.json"
SUMS = "SHA256SUMS"
README = "README.txt"
MANIFEST_FORMAT = "heaparchive-export-bundle"
MANIFEST_VERSION = 1
_HASH_CHUNK = 1 << 20


@dataclass
class ExportResult:
    outdir: Path
    format: str
    snapshot: str
    tags: list[str]
    runs: list[str]
    skipped: list[dict] = field(default_factory=list)
    n_files: int = 0
    n_bytes: int = 0

    def to_dict(self) -> dict:
        return {"outdir": str(self.outdir), "format": self.format, "snapshot": self.snapshot, "tags": self.tags,
                "runs": self.runs, "skipped": self.skipped, "files": self.n_files, "bytes": self.n_bytes}


def command_line(outdir, *, runs=None, where=None, fmt="netcdf", at=None, with_raw=False, force=False,
                 with_report=False) -> str:
    """The `heaparchive export` command equivalent to these options (for history and the manifest)."""
    args = ["heaparchive", "export", str(outdir), "--format", fmt]
    for r in runs or []:
        args += ["--runs", r]
    if where:
        args += ["--where", where]
    if at:
        args += ["--at", at]
    if with_raw:
        args.append("--with-raw")
    if with_report:
        args.append("--report")
    if force:
        args.append("--force")
    return shlex.join(args)


# ---- selection -------------------------------------------------------------------
def _split_ids(runs) -> list[str]:
    out: list[str] = []
    if isinstance(runs, str):
        runs = [runs]
    for item in runs or []:
        for rid in str(item).split(","):
            rid = rid.strip()
            if rid and rid not in out:
                out.append(rid)
    return out


def select_runs(root, runs=None, where: str | None = None) -> tuple[list[str], list[dict]]:
    """(run ids to export, [{run_id, reason}] skipped). Runs named explicitly must be
    exportable (NotFoundError / InputError otherwise); others that are not are skipped."""
    from ..archive.query import catalog, compile_where

    named = _split_ids(runs)
    skipped: list[dict] = []
    if named:
        pred = compile_where(where) if where else None
        rows = {r["run_id"]: r for r in catalog(root)} if pred else {}
        chosen = []
        for rid in named:
            if not layout.has_run(root, rid):
                raise layout.no_run(root, rid, "in the archive at this version")
            why = not_processed_reason(root, rid)
            if why is not None:
                raise InputError(f"export: run {rid!r} is {why}: run `heaparchive process {rid}` first")
            if pred is not None and not pred(rows[rid]):
                skipped.append({"run_id": rid, "reason": "excluded by --where"})
                continue
            chosen.append(rid)
    else:
        chosen = []
        for row in catalog(root, where):
            why = run_id_problem(row["run_id"]) or not_processed_reason(root, row["run_id"])
            if why is None:
                chosen.append(row["run_id"])
            else:
                skipped.append({"run_id": row["run_id"], "reason": why})
    seen: dict[str, str] = {}
    for rid in chosen:
        check_run_id(rid)
        if rid.lower() in seen:
            raise InputError(f"export: run ids {seen[rid.lower()]!r} and {rid!r} differ only in case and would "
                             "collide on case-insensitive file systems; export them separately")
        seen[rid.lower()] = rid
    if not chosen:
        what = f"{len(skipped)} selected, none exportable" if skipped else "no run matches the selection"
        raise InputError(f"export: nothing to export ({what})")
    return chosen, skipped


# ---- the destination ---------------------------------------------------------------
def _contains(outer: Path, inner: Path) -> bool:
    try:
        inner.resolve().relative_to(outer.resolve())
        return True
    except ValueError:
        return False


def check_outdir(outdir: Path, *, force: bool, archive_path: Path | None) -> None:
    """Refuse a file, a folder inside the archive, a non-empty folder without force, and (even
    with force) a folder holding anything but an earlier bundle as its manifest lists it
    (`outputs.check_outdir`): an archive, the current or home directory, a foreign file."""
    if archive_path is not None and _contains(archive_path, outdir):
        raise InputError(f"export: {outdir} is inside the archive {archive_path}; choose another folder")
    check_outdir_of(outdir, "export", force=force, listed=bundle_files)


def bundle_files(folder: Path) -> dict[str, int] | None:
    """The files (path -> size) an export bundle's manifest lists, itself included; None: no bundle."""
    import json

    try:
        doc = json.loads((folder / MANIFEST).read_text(encoding="utf-8"))
        if doc.get("format") != MANIFEST_FORMAT:
            return None
        files = {e["path"]: int(e["size"]) for e in doc["files"]}
    except (OSError, ValueError, KeyError, TypeError, AttributeError):
        return None
    return {**files, MANIFEST: (folder / MANIFEST).stat().st_size}


# ---- hashing and the manifest -----------------------------------------------------------
def sha256_file(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        while b := fh.read(_HASH_CHUNK):
            h.update(b)
    return h.hexdigest()


def list_files(root: Path) -> list[str]:
    """Every file under root as a sorted '/'-separated relative path (symlinks included as files)."""
    out = []
    for dirpath, dirnames, filenames in os.walk(root, followlinks=False):
        d = Path(dirpath)
        for name in filenames + [n for n in dirnames if (d / n).is_symlink()]:
            out.append((d / name).relative_to(root).as_posix())
    return sorted(out)


def _file_entries(root: Path, known: dict[str, tuple[int, str]]) -> list[dict]:
    entries = []
    for rel in list_files(root):
        if rel == MANIFEST:
            continue
        size, sha = known.get(rel) or ((root / rel).stat().st_size, sha256_file(root / rel))
        entries.append({"path": rel, "size": size, "sha256": sha})
    return entries


# ---- README -------------------------------------------------------------------------------
def _readme(*, fmt: str, created: str, command: str, snapshot: str, tags: list[str], archive: str,
            runs: list[dict], skipped: list[dict], with_raw: bool, with_report: bool = False) -> str:
    w = WRITERS[fmt]
    summary_name, run_name, run_text = w.summary_name, " + ".join(w.run_files("<run_id>")), w.description
    tag_text = f" (tag {', '.join(tags)})" if tags else " (untagged)"
    lines = [
        "heaparchive export bundle",
        "=========================",
        "",
        f"Created {created} by heaparchive {__version__}",
        f"from archive {archive}, snapshot {snapshot}{tag_text}.",
        f"Command: {command}",
        "",
        "Files",
        "-----",
        f"{MANIFEST:<22} every other file with its size and sha256; the archive snapshot and tags, the code",
        f"{'':<22} version, and each run's summary and provenance (pipeline, its sha256, code version, input sha256)",
        f"{SUMS:<22} the same checksums: `sha256sum -c {SUMS}` (or `heaparchive verify DIR`)",
        f"{README:<22} this file",
        f"{summary_name:<22} one row per run: run_id, date, mode, material, regime and the summary numbers below",
        f"{run_name}",
        *textwrap.wrap(run_text, 110, initial_indent=" " * 23, subsequent_indent=" " * 23),
        f"{'schemas/':<22} JSON Schemas of the run metadata, rig log and pipeline files",
    ]
    if with_raw:
        lines += [f"{'raw/<run_id>/':<22} the video (or frame folder) and rig log of each run, bit-exact as "
                  "ingested (their sha256 are the input_sha256 of the provenance)"]
    if with_report:
        lines += [f"{'report/index.html':<22} the browsable report of these runs (open it in a web browser, offline)"]
    lines += ["", f"Runs ({len(runs)})", "----"]
    for r in runs:
        s = r.get("summary") or {}
        vals = "  ".join(f"{k}={'-' if s.get(k) is None else s.get(k)}"
                         for k in ("regime", "F_in_cm2_s", "X_c_cm", "X_c_min_cm", "t_c_s", "theta_s_deg"))
        lines.append(f"{r['run_id']}  mode={r.get('mode') or s.get('mode')}  {vals}")
    if skipped:
        lines += ["", "Not exported", "------------"] + [f"{s['run_id']}: {s['reason']}" for s in skipped]
    lines += _readme_quantities()
    lines += [
        "",
        "t is in seconds since the first grains touched the cell floor (the video time of that instant is",
        "t0_video_s); t_video is the video clock (0 = first frame). Missing values are NaN (_FillValue NaN)",
        "in the NetCDF/Zarr files (-1 for the count n_avalanches) and an empty cell in the CSV files.",
        "",
        "Opening (Python): xarray.open_dataset('runs/<run_id>.nc'), xarray.open_zarr('runs/<run_id>.zarr'),",
        "pandas.read_csv('runs/<run_id>.csv'). MATLAB: ncread('runs/<run_id>.nc', 'X'), readtable(...).",
        "",
        "How to cite",
        "-----------",
        f"The method: {cf.REFERENCE}.",
        f"These data: heaparchive export of archive snapshot {snapshot}{tag_text}, created {created[:10]}.",
        "Please quote the snapshot id (and tag), so that others can read exactly this version.",
        "",
    ]
    return "\n".join(lines)


def _readme_quantities() -> list[str]:
    """The README's table of the variables, with units and long names."""
    lines = ["", "Quantities (units in UDUNITS form)", "----------"]
    for name, (units, long_name) in SERIES_VARS.items():
        lines.append(f"{name:<14} {units:<9} {long_name}")
    lines.append(f"{'surface':<14} {'cm':<9} free-surface height above the floor at xpos, per video frame")
    lines.append(f"{'wall_line':<14} {'-':<9} the space-time line along the closed wall at height ypos, per video "
                 "frame (units and long_name in the file)")
    lines.append(f"{'t_video':<14} {'s':<9} frame time on the video clock (0 = first video frame)")
    lines.append(f"{'xpos, ypos':<14} {'cm':<9} distance from the closed wall along the floor; height above the floor")
    for name, (units, long_name) in SUMMARY_VARS.items():
        lines.append(f"{name:<14} {units or '-':<9} {long_name}")
    lines.append(f"{'<key>_stderr':<14} {'of key':<9} standard error of X_c_cm, t_c_s, theta_s_deg, F_in_cm2_s, h_cm")
    lines.append(f"{'quality':<14} {'-':<9} self-checks: ok, suspect (quality_flags names the failed checks) or "
                 "unknown (processed before the checks)")
    return lines


# ---- the export -------------------------------------------------------------------------------
def export_bundle(archive, outdir, *, runs=None, where: str | None = None, fmt: str = "netcdf",
                  at: str | None = None, with_raw: bool = False, force: bool = False,
                  with_report: bool = False, progress: ProgressFn = noop) -> ExportResult:
    """Export the selected runs of one archive version as a self-describing bundle at OUTDIR.
    `progress(what)` is told each step as it starts."""
    from ..archive.repo import Archive

    if fmt not in FORMATS:
        raise InputError(f"export: unknown format {fmt!r} (choose {', '.join(FORMATS)})")
    given = str(outdir)
    outdir = Path(outdir).absolute()
    arch = archive if isinstance(archive, Archive) else Archive.open(archive)
    check_outdir(outdir, force=force, archive_path=arch.location.local)
    view = arch.read(at)
    tags = _tags_of(arch, view.snapshot, at)
    chosen, skipped = select_runs(view.root, runs, where)

    created = dt.datetime.now(dt.timezone.utc).replace(microsecond=0).isoformat().replace("+00:00", "Z")
    command = command_line(given, runs=_split_ids(runs), where=where, fmt=fmt, at=at, with_raw=with_raw, force=force,
                           with_report=with_report)
    ctx = Context(snapshot=view.snapshot, tags=tuple(tags),
                  history=f"{created} heaparchive {__version__}: {command} (archive snapshot {view.snapshot})",
                  archive=str(arch.location.url))

    with translated(f"export {outdir}", outdir.parent, unchanged=f"nothing was left at {outdir}"):
        entries = _build(view, outdir, arch, chosen, skipped, ctx, fmt=fmt, tags=tags, at=at, runs=runs,
                         where=where, created=created, command=command, with_raw=with_raw, with_report=with_report,
                         progress=progress)
    total = sum(e["size"] for e in entries) + (outdir / MANIFEST).stat().st_size
    return ExportResult(outdir, fmt, view.snapshot, tags, chosen, skipped, len(entries) + 1, total)


def _build(view, outdir: Path, arch, chosen, skipped, ctx: Context, *, fmt: str, tags: list[str], at, runs, where,
           created: str, command: str, with_raw: bool, with_report: bool,
           progress: ProgressFn = noop) -> list[dict]:
    """Write the bundle in a hidden folder beside OUTDIR and rename it into place; its file entries."""
    outdir.parent.mkdir(parents=True, exist_ok=True)
    tmp = staging_dir(outdir)
    try:
        known: dict[str, tuple[int, str]] = {}
        progress(f"{len(chosen)} run file(s), {fmt}")
        run_entries = _write_runs(view.root, chosen, ctx, WRITERS[fmt], tmp, known, with_raw=with_raw)
        _copy_schemas(tmp)
        if with_report:
            from ..report import build_report

            build_report(view, tmp / "report", f"run_id in {dumps(chosen)}", ref=at,
                         progress=lambda what: progress(f"report: {what}"))
        progress("manifest and checksums")
        (tmp / README).write_text(_readme(fmt=fmt, created=created, command=command, snapshot=view.snapshot,
                                          tags=tags, archive=ctx.archive, runs=run_entries, skipped=skipped,
                                          with_raw=with_raw, with_report=with_report), encoding="utf-8")
        body = _file_entries(tmp, known)
        (tmp / SUMS).write_text("".join(f"{e['sha256']}  {e['path']}\n" for e in body), encoding="utf-8")
        entries = _file_entries(tmp, {**known, **{e["path"]: (e["size"], e["sha256"]) for e in body}})
        manifest = {
            "format": MANIFEST_FORMAT, "manifest_version": MANIFEST_VERSION,
            "created": created, "code_version": __version__, "command": command,
            "archive": {"location": ctx.archive, "ref": at or "main", "snapshot": view.snapshot,
                        "tag": tags[0] if tags else None, "tags": tags},
            "export": {"format": fmt, "with_raw": with_raw, "with_report": with_report, "runs": _split_ids(runs) or None, "where": where},
            "runs": run_entries, "skipped": skipped,
            "files": entries,
        }
        (tmp / MANIFEST).write_text(dumps(manifest, indent=2) + "\n",
                                    encoding="utf-8")
        place_outdir(tmp, outdir)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return entries


def _tags_of(arch, snapshot: str, at: str | None) -> list[str]:
    """The tags on `snapshot`, sorted, the one asked for (`at`) first."""
    tags = sorted(t for t, sid in arch.tags().items() if sid == snapshot)
    if at in tags:
        tags.remove(at)
        tags.insert(0, at)
    return tags


def _write_runs(root, chosen: list[str], ctx: Context, writer: Writer, tmp: Path,
                known: dict[str, tuple[int, str]], *, with_raw: bool) -> list[dict]:
    """Each run's files, its raw inputs when asked (their sizes and hashes into `known`),
    then the summary; the runs' manifest entries."""
    runs_dir = tmp / "runs"
    runs_dir.mkdir()
    datasets, run_entries = [], []
    for rid in chosen:
        ds = run_dataset(root, rid, ctx)
        writer.write_run(ds, runs_dir / f"{rid}{writer.suffix}")
        info = layout.run_info(root, rid)
        entry = {"run_id": rid, "files": writer.run_files(rid), "mode": ds.attrs.get("mode"),
                 "input_sha256": info["ingest"].get("video_sha256"),
                 "summary": info["summary"], "provenance": info["provenance"]}
        if with_raw:
            entry["raw"] = _write_run_raw(root, rid, tmp, known)
        run_entries.append(entry)
        datasets.append(ds.drop_vars([v for v in ds.data_vars if ds[v].ndim]))  # keep scalars + attrs
    writer.write_summary(summary_dataset(datasets, ctx), tmp / f"summary{writer.suffix}")
    return run_entries


def _write_run_raw(root, rid: str, tmp: Path, known: dict[str, tuple[int, str]]) -> list[str]:
    """A run's inputs bit-exact under raw/<run_id>/; their bundle paths."""
    rels = []
    for f in write_raw(layout.run_group(root, rid), tmp / "raw" / rid):
        rel = f.path.relative_to(tmp).as_posix()
        known[rel] = (f.size, f.sha256)
        rels.append(rel)
    return rels


def _copy_schemas(tmp: Path) -> None:
    from ..resources import data_dir

    schemas = tmp / "schemas"
    schemas.mkdir()
    for f in sorted(data_dir("schemas").glob("*.json")):
        shutil.copyfile(f, schemas / f.name)
