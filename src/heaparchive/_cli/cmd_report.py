"""`heaparchive report`: the static HTML report of one archive version."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Optional

import typer

from .app import app
from .common import ArchiveOpt, AtOpt, DebugOpt, JsonOpt, emit_json, guarded, steps


@app.command()
@guarded
def report(
    outdir: Annotated[Path, typer.Argument(help="Folder to write (refused when not empty, unless --force).")],
    where: Annotated[Optional[str], typer.Option("--where", help='Runs to include, e.g. \'mode == "fixed"\'.')] = None,
    force: Annotated[bool, typer.Option("--force", help="Replace an earlier report at OUTDIR.")] = False,
    include_suspect: Annotated[bool, typer.Option("--include-suspect", help="Also fit runs whose self-checks "
                                                  "failed (left out of the comparison by default).")] = False,
    at: AtOpt = None, archive: ArchiveOpt = None, json_out: JsonOpt = False, debug: DebugOpt = False,
) -> None:
    """A static, offline HTML report: the catalog, a page per run, compare and scaling."""
    from ..archive.repo import Archive
    from ..report import build_report

    view = Archive.open(archive).read(at)
    with steps("report", json_out) as progress:
        files = build_report(view, outdir, where, ref=at, force=force, include_suspect=include_suspect,
                             progress=progress)
    index = Path(outdir).absolute() / "index.html"
    if json_out:
        emit_json({"outdir": str(Path(outdir).absolute()), "index": str(index), "snapshot": view.snapshot,
                   "files": [str(f) for f in files]})
        return
    typer.echo(f"{index}: {len(files)} files, snapshot {view.snapshot}")
