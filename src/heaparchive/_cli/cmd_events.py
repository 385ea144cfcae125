"""`heaparchive events RUN_ID`: the avalanche / front catalog of a run's intermittent regime."""

from __future__ import annotations

from typing import Annotated

import typer

from .app import app
from .common import ArchiveOpt, AtOpt, DebugOpt, JsonOpt, emit_json, guarded, table

#: table columns: (field, header, decimals)
COLUMNS = [("t_s", "t_s", 2), ("plateau_start_s", "plateau_start", 2), ("plateau_s", "plateau", 2),
           ("plateau_mass_s", "plateau_mass", 2), ("dX_cm", "dX_cm", 3), ("theta_before_deg", "th_before", 2),
           ("theta_after_deg", "th_after", 2), ("front_speed_cm_s", "front_cm_s", 1),
           ("avalanche_s", "aval_s", 3), ("avalanche_speed_cm_s", "aval_cm_s", 1), ("partial", "partial", 0)]


def format_events(d: dict) -> str:
    """The catalog as a text table (- = not measurable)."""
    rows = [{**e, "partial": None if e["partial"] is None else ("yes" if e["partial"] else "no")} for e in d["events"]]
    return f"run {d['run_id']}: {len(rows)} avalanche(s)\n" + table(rows, COLUMNS)


@app.command()
@guarded
def events(
    run_id: Annotated[str, typer.Argument(help="Run id.")],
    at: AtOpt = None, archive: ArchiveOpt = None, json_out: JsonOpt = False, debug: DebugOpt = False,
) -> None:
    """The avalanche / front catalog of a run's intermittent regime (one row per avalanche)."""
    from ..archive.repo import Archive
    from ..archive.query import run_events

    d = run_events(Archive.open(archive).read(at), run_id)
    if json_out:
        emit_json(d)
        return
    typer.echo(format_events(d))
