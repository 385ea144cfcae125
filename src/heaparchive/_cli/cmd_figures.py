"""`heaparchive figures`: the paper's figures from one archive version."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Optional

import typer

from .app import app
from .common import ArchiveOpt, AtOpt, DebugOpt, JsonOpt, emit_json, guarded, steps


@app.command()
@guarded
def figures(
    outdir: Annotated[Path, typer.Argument(help="Folder to write (refused when not empty, unless --force).")],
    where: Annotated[Optional[str], typer.Option("--where", help='Runs to draw, e.g. \'F_in_cm2_s > 2\'.')] = None,
    include_suspect: Annotated[bool, typer.Option("--include-suspect", help="Also draw runs whose self-checks "
                                                  "failed (left out by default).")] = False,
    force: Annotated[bool, typer.Option("--force", help="Replace earlier figures at OUTDIR (nothing else).")] = False,
    at: AtOpt = None, archive: ArchiveOpt = None, json_out: JsonOpt = False, debug: DebugOpt = False,
) -> None:
    """The paper's Figs. 1b, 2, 3, 4a/b, 5 and the avalanche statistics as 300 dpi PNG, PDF and SVG."""
    from ..archive.repo import Archive
    from ..figures.folder import make_figures

    view = Archive.open(archive).read(at)
    with steps("figures", json_out) as progress:
        files = make_figures(view, outdir, where=where, include_suspect=include_suspect, force=force,
                             progress=progress)
    if json_out:
        emit_json({"outdir": str(Path(outdir).absolute()), "snapshot": view.snapshot,
                   "files": [str(f) for f in files]})
        return
    typer.echo(f"{Path(outdir).absolute()}: {len(files)} files, snapshot {view.snapshot}")
