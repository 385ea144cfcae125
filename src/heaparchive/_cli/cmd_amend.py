"""The amend command: replace an ingested run's metadata or rig log, as a new commit."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Optional

import typer

from .app import app
from .common import ArchiveOpt, DebugOpt, JsonOpt, emit_json, guarded


@app.command()
@guarded
def amend(
    run_id: Annotated[str, typer.Argument(help="The run to correct.")],
    meta: Annotated[Optional[Path], typer.Option("--meta", help="The run's corrected metadata JSON.")] = None,
    rig_log: Annotated[Optional[Path], typer.Option("--rig-log", help="The run's corrected rig log.")] = None,
    archive: ArchiveOpt = None, json_out: JsonOpt = False, debug: DebugOpt = False,
) -> None:
    """Correct a run's metadata and/or rig log in one new commit (the old version stays in history).

    The new inputs are checked as at ingest; products that depend on what changed become stale
    (`heaparchive reprocess` recomputes them)."""
    from ..api.archive import open_archive

    res = open_archive(archive, mode="w").amend(run_id, meta=meta, rig_log=rig_log)
    if json_out:
        emit_json(res.to_dict())
        return
    for w in res.warnings:
        typer.echo(f"warning: {w}", err=True)
    if res.status == "unchanged":
        typer.echo(f"{run_id}: unchanged (the given inputs are the stored ones), nothing written")
        return
    stale = (f"products stale ({', '.join(res.stale)}): run `heaparchive reprocess`" if res.stale
             else "products current (or none yet)")
    typer.echo(f"{run_id}: amended {' and '.join(res.changed)} in snapshot {res.snapshot} "
               f"(previous version {res.previous_snapshot}); {stale}")
