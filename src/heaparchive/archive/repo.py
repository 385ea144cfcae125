"""The archive: an icechunk repository of Zarr v3 groups, one commit per action.

This is the only module that imports icechunk. Writers go through
`Archive.transaction`, which takes the commit lock, opens a session on the tip
of `main`, hands the caller the root group, and commits only if the caller
returned normally: an exception (or a kill) leaves the archive as it was.
"""

from __future__ import annotations

import datetime as dt
import getpass
import os
import socket
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any, Iterator

import zarr

from .. import __version__
from ..errors import ArchiveError, NotFoundError
from . import lock as _lock
from .location import Location, check_creatable, parse_location

BRANCH = "main"
LAYOUT_VERSION = 1


def _icechunk():
    import icechunk

    icechunk.set_logs_filter(os.environ.get("HEAPARCHIVE_ICECHUNK_LOG", "error"))
    return icechunk


@dataclass(frozen=True)
class Version:
    """One commit of the archive."""

    id: str
    message: str
    time: str
    metadata: dict

    def to_dict(self) -> dict:
        return {"id": self.id, "message": self.message, "time": self.time, "metadata": self.metadata}


@dataclass
class View:
    """A read-only look at one version: the root group and the snapshot it shows."""

    root: zarr.Group
    snapshot: str
    ref: str


class Archive:
    """Open (or create) an archive; read versions; write through transactions."""

    def __init__(self, location: Location, repo: Any):
        self.location = location
        self._repo = repo

    # ---- opening -------------------------------------------------------------
    @classmethod
    def open(cls, where: str | os.PathLike | Location | None = None, *, create: bool = False) -> "Archive":
        loc = where if isinstance(where, Location) else parse_location(where)
        ic = _icechunk()
        if loc.local is not None and not loc.exists():
            if not create:
                raise NotFoundError(f"no archive at {loc.local} (ingest a run to create one, or pass --archive)")
            check_creatable(loc)
            loc.local.mkdir(exist_ok=True)
            with _lock.exclusive(loc.lock_path, what=str(loc.local)):
                if not loc.exists():
                    loc.local.mkdir(exist_ok=True)
                    repo = ic.Repository.create(loc.storage())
                    arch = cls(loc, repo)
                    arch._init_layout()
                    return arch
        try:
            repo = ic.Repository.open_or_create(loc.storage()) if (create and loc.local is None) else \
                ic.Repository.open(loc.storage())
        except Exception as e:  # icechunk raises its own error types
            raise ArchiveError(f"archive: cannot open {loc.url}: {str(e).splitlines()[0][:200]}") from None
        arch = cls(loc, repo)
        if create and loc.local is None:
            arch._init_layout_if_missing()
        return arch

    def _init_layout(self) -> None:
        session = self._repo.writable_session(BRANCH)
        root = zarr.open_group(session.store, mode="a")
        root.attrs.update({"heaparchive": {"layout_version": LAYOUT_VERSION, "created_by": __version__},
                           "sha256_index": {}})
        root.require_group("runs")
        session.commit("Create heaparchive archive", metadata=self._commit_meta("init"))

    def _init_layout_if_missing(self) -> None:
        view = self.read()
        if "heaparchive" not in view.root.attrs:
            with self.transaction("Create heaparchive archive", command="init") as root:
                root.attrs.update({"heaparchive": {"layout_version": LAYOUT_VERSION, "created_by": __version__},
                                   "sha256_index": {}})
                root.require_group("runs")

    # ---- reading -------------------------------------------------------------
    def resolve(self, ref: str | None = None) -> tuple[str, dict]:
        """REF (tag, branch or snapshot id; None = tip of main) -> (snapshot id, session kwargs)."""
        if ref is None or ref == BRANCH:
            return self._repo.lookup_branch(BRANCH), {"branch": BRANCH}
        if ref in self._repo.list_tags():
            return self._repo.lookup_tag(ref), {"tag": ref}
        if ref in self._repo.list_branches():
            return self._repo.lookup_branch(ref), {"branch": ref}
        try:
            self._repo.lookup_snapshot(ref)
        except Exception:
            raise NotFoundError(f"unknown version {ref!r}: not a tag, branch or snapshot id of this archive") from None
        return ref, {"snapshot_id": ref}

    def read(self, ref: str | None = None) -> View:
        sid, kw = self.resolve(ref)
        session = self._repo.readonly_session(**kw)
        return View(zarr.open_group(session.store, mode="r"), sid, ref or BRANCH)

    def head(self) -> str:
        return self._repo.lookup_branch(BRANCH)

    def history(self, ref: str | None = None, limit: int | None = None) -> list[Version]:
        sid, _ = self.resolve(ref)
        out = []
        for info in self._repo.ancestry(snapshot_id=sid):
            out.append(Version(info.id, info.message, info.written_at.astimezone(dt.timezone.utc).isoformat(),
                               dict(info.metadata or {})))
            if limit and len(out) >= limit:
                break
        return out

    def tags(self) -> dict[str, str]:
        return {t: self._repo.lookup_tag(t) for t in sorted(self._repo.list_tags())}

    def create_tag(self, name: str, ref: str | None = None) -> str:
        if name in self._repo.list_tags():
            raise ArchiveError(f"tag {name!r} already exists (tags are immutable); choose another name")
        sid, _ = self.resolve(ref)
        try:
            self._repo.create_tag(name, sid)
        except Exception as e:
            raise ArchiveError(f"cannot create tag {name!r}: {str(e).splitlines()[0][:200]}") from None
        return sid

    # ---- writing -------------------------------------------------------------
    @staticmethod
    def _commit_meta(command: str, **extra: Any) -> dict:
        try:
            user = getpass.getuser()
        except Exception:
            user = "unknown"
        meta = {"command": command, "user": user, "host": socket.gethostname(), "code_version": __version__,
                "pid": os.getpid()}
        meta.update({k: v for k, v in extra.items() if v is not None})
        return meta

    @contextmanager
    def transaction(self, message: str, *, command: str, lock_timeout_s: float = 600.0,
                    **metadata: Any) -> Iterator[zarr.Group]:
        """Write on the tip of main and commit once, under the cross-process lock.

        The caller writes into the yielded root group. Nothing is committed if it
        raises or if it changed nothing; the commit's snapshot id is then in
        `self.last_commit` (None when nothing was written)."""
        self.last_commit: str | None = None
        ic = _icechunk()
        with _lock.exclusive(self.location.lock_path, lock_timeout_s, what=str(self.location.url)):
            session = self._repo.writable_session(BRANCH)
            root = zarr.open_group(session.store, mode="a")
            yield root
            if not session.has_uncommitted_changes:
                return
            meta = self._commit_meta(command, **metadata)
            try:
                if self.location.local is None:
                    self.last_commit = session.commit(message, metadata=meta, rebase_with=ic.BasicConflictSolver())
                else:
                    self.last_commit = session.commit(message, metadata=meta)
            except ic.ConflictError as e:
                raise ArchiveError(f"commit conflict on {self.location.url}: {e}") from None

    # ---- maintenance -----------------------------------------------------------
    def expire_and_gc(self, older_than: dt.datetime, *, dry_run: bool) -> dict:
        """Expire snapshots older than `older_than` that no tag or branch needs, then GC."""
        tagged = set(self.tags().values())
        with _lock.exclusive(self.location.lock_path, what=str(self.location.url)):
            if dry_run:
                candidates = [v.id for v in self.history() if dt.datetime.fromisoformat(v.time) < older_than
                              and v.id not in tagged]
                summary = self._repo.garbage_collect(older_than, dry_run=True)
                return {"dry_run": True, "expire_candidates": candidates,
                        "chunks_deleted": summary.chunks_deleted, "bytes_deleted": summary.bytes_deleted}
            expired = self._repo.expire_snapshots(older_than)
            summary = self._repo.garbage_collect(older_than)
        return {"dry_run": False, "expired": sorted(expired), "chunks_deleted": summary.chunks_deleted,
                "bytes_deleted": summary.bytes_deleted}
