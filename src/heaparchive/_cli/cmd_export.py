"""Commands on bundles: export, verify."""

from __future__ import annotations

from enum import Enum
from pathlib import Path
from typing import Annotated, List, Optional

import typer

from ..export.formats import FORMATS, help_text
from .app import app
from .common import ArchiveOpt, AtOpt, DebugOpt, JsonOpt, emit_json, guarded, steps


#: the --format choices: the export formats' names
Format = Enum("Format", [(name, name) for name in FORMATS], type=str)


@app.command()
@guarded
def export(
    outdir: Annotated[Path, typer.Argument(help="Folder to create (refused when not empty, unless --force).")],
    runs: Annotated[Optional[List[str]], typer.Option("--runs", help="Run to export (repeat, or ID,ID,...); "
                                                      "default: every processed run.")] = None,
    where: Annotated[Optional[str], typer.Option("--where", help='Selection, e.g. \'mode == "fixed"\'.')] = None,
    fmt: Annotated[Format, typer.Option("--format", help=help_text())] = Format("netcdf"),
    with_raw: Annotated[bool, typer.Option("--with-raw", help="Add each run's video and rig log, bit-exact.")] = False,
    force: Annotated[bool, typer.Option("--force", help="Replace an earlier export at OUTDIR (nothing else).")] = False,
    report: Annotated[bool, typer.Option("--report", help="Add the browsable HTML report of the runs (report/).")] = False,
    at: AtOpt = None, archive: ArchiveOpt = None, json_out: JsonOpt = False, debug: DebugOpt = False,
) -> None:
    """A self-describing bundle for collaborators: data files, manifest.json (sha256), README.txt, schemas."""
    from ..export import export_bundle

    with steps("export", json_out) as progress:
        res = export_bundle(archive, outdir, runs=runs, where=where, fmt=fmt.value, at=at, with_raw=with_raw,
                            force=force, with_report=report, progress=progress)
    if json_out:
        emit_json(res.to_dict())
        return
    for s in res.skipped:
        typer.echo(f"note: {s['run_id']} not exported: {s['reason']}", err=True)
    tag = f" ({', '.join(res.tags)})" if res.tags else ""
    typer.echo(f"{res.outdir}: {len(res.runs)} run(s), {res.n_files} files, {res.n_bytes} bytes, "
               f"{res.format}, snapshot {res.snapshot}{tag}")


@app.command()
@guarded
def verify(
    outdir: Annotated[Path, typer.Argument(help="An export bundle.")],
    archive: Annotated[Optional[str], typer.Option("--archive", help="Accepted for uniformity and ignored: "
                                                   "a bundle is checked on its own.", show_default=False)] = None,
    json_out: JsonOpt = False, debug: DebugOpt = False,
) -> None:
    """Re-check a bundle: every file's size and sha256, nothing missing, nothing extra."""
    from ..export import verify_bundle

    res = verify_bundle(outdir)
    if json_out:
        emit_json(res.to_dict())
        return
    typer.echo(f"{res.outdir}: OK, {res.n_files} files ({res.n_bytes} bytes) match manifest.json")
