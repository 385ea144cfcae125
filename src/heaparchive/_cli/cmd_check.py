"""`heaparchive check`: the archive's scrub, exit 1 naming each damaged run."""

from __future__ import annotations

import sys
import time
from typing import Annotated

import typer

from .app import app
from .common import ArchiveOpt, DebugOpt, JsonOpt, emit_json, guarded


def _bar(total: int):
    """A self-overwriting line on stderr: bytes read of the total, and the time left."""
    t0, last = time.monotonic(), [0.0]

    def show(done: int, _total: int) -> None:
        now = time.monotonic()
        if now - last[0] < 0.5 and done < total:
            return
        last[0] = now
        rate = done / max(now - t0, 1e-9)
        left = (total - done) / rate if rate > 0 else 0.0
        sys.stderr.write(f"\rcheck --deep: {done / 2**20:8.1f} of {total / 2**20:.1f} MB  {left:5.0f} s left ")
        if done >= total:
            sys.stderr.write("\n")
        sys.stderr.flush()

    return show


@app.command()
@guarded
def check(
    deep: Annotated[bool, typer.Option("--deep", help="Read every byte: re-hash the raw inputs, decode "
                                       "every product chunk (default: metadata and sizes only).")] = False,
    archive: ArchiveOpt = None, json_out: JsonOpt = False, debug: DebugOpt = False,
) -> None:
    """A scrub: raw inputs against their sha256, products readable, catalog consistent, tags and branches
    resolved. Exit 1 naming each damaged run, and how to restore."""
    from ..archive.repo import Archive
    from ..archive.scrub import RESTORE, check as do_check

    show = not json_out and sys.stderr.isatty()
    res = do_check(Archive.open(archive), deep=deep, progress_factory=_bar if show else None)
    if json_out:
        emit_json(res.to_dict())
        raise typer.Exit(0 if res.ok else 1)
    for p in res.problems:
        typer.echo(f"damaged: {p}", err=True)
    for rid, found in sorted(res.damaged.items()):
        typer.echo(f"damaged: run {rid}: {'; '.join(found)}", err=True)
    kind = "deep (every byte read)" if deep else "fast (metadata and sizes; --deep reads every byte)"
    if res.ok:
        typer.echo(f"OK: {res.runs_checked} run(s) at snapshot {res.snapshot}, {kind}")
        return
    typer.echo(RESTORE, err=True)
    typer.echo(f"{len(res.damaged)} of {res.runs_checked} run(s) damaged, {len(res.problems)} other problem(s); {kind}")
    raise typer.Exit(1)
