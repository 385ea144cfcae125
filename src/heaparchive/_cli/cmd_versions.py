"""Commands on versions: log, tag, gc."""

from __future__ import annotations

from typing import Annotated, Optional

import typer

from .app import app
from .common import ArchiveOpt, AtOpt, DebugOpt, JsonOpt, emit_json, guarded


@app.command()
@guarded
def log(
    limit: Annotated[Optional[int], typer.Option("--limit", "-n", min=1, help="Show at most N versions.")] = None,
    at: AtOpt = None, archive: ArchiveOpt = None, json_out: JsonOpt = False, debug: DebugOpt = False,
) -> None:
    """History of the archive, newest first."""
    from ..api.archive import open_archive

    arch = open_archive(archive, at=at)
    versions = arch.log(limit)
    if json_out:
        emit_json([v.to_dict() for v in versions])
        return
    tags: dict[str, list[str]] = {}
    for name, sid in arch.tags().items():
        tags.setdefault(sid, []).append(name)
    for v in versions:
        t = f" [{', '.join(tags[v.id])}]" if v.id in tags else ""
        who = v.metadata.get("user", "")
        typer.echo(f"{v.id}  {v.time[:19]}  {who:<8} {v.message}{t}")


@app.command()
@guarded
def tag(
    name: Annotated[str, typer.Argument(help="Tag name (immutable once made).")],
    at: AtOpt = None, archive: ArchiveOpt = None, json_out: JsonOpt = False, debug: DebugOpt = False,
) -> None:
    """Name a version (default: the latest). Reusing a name is refused."""
    from ..api.archive import open_archive

    sid = open_archive(archive, mode="w").tag(name, at)
    emit_json({"tag": name, "snapshot": sid}) if json_out else typer.echo(f"{name} -> {sid}")


@app.command()
@guarded
def gc(
    older_than_days: Annotated[float, typer.Option("--older-than-days", min=0.0,
                                                   help="Expire untagged snapshots older than this.")] = 30.0,
    dry_run: Annotated[bool, typer.Option("--dry-run", help="Say what would go; delete nothing.")] = False,
    archive: ArchiveOpt = None, json_out: JsonOpt = False, debug: DebugOpt = False,
) -> None:
    """Expire old untagged snapshots and collect their garbage. Tagged versions are never touched."""
    from ..api.archive import open_archive

    res = open_archive(archive, mode="w").gc(older_than_days, dry_run=dry_run)
    if json_out:
        emit_json(res)
        return
    if dry_run:
        typer.echo(f"would expire {len(res['expire_candidates'])} snapshot(s); "
                   f"would delete {res['chunks_deleted']} chunk(s), {res['bytes_deleted']} bytes")
    else:
        typer.echo(f"expired {len(res['expired'])} snapshot(s); deleted {res['chunks_deleted']} chunk(s), "
                   f"{res['bytes_deleted']} bytes")
