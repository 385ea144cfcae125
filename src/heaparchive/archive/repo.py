"""The archive: an icechunk repository of Zarr v3 groups, one commit per action.

This is the only module that imports icechunk. Writers go through
`Archive.write` (or the `Archive.transaction` block it is built on), which
takes the commit lock, opens a session on the tip of `main`, hands the caller
the root group, and commits only if the caller returned normally: an
exception (or a kill) leaves the archive as it was. On object stores, where
there is no lock, `write` runs the caller again on the new tip when its
commit conflicts with a concurrent one. See docs/archive-layout.md.
"""

from __future__ import annotations

import datetime as dt
import getpass
import os
import random
import shutil
import socket
import time
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any, Callable, Iterator, TypeVar

import zarr

from .. import __version__
from ..errors import ArchiveError, InputError, NotFoundError, OutOfSpaceError
from . import catalog as _catalog
from . import lock as _lock
from . import space as _space
from .location import Location, check_creatable, parse_location

BRANCH = "main"
LAYOUT_VERSION = 1
T = TypeVar("T")


def _lock_timeout() -> float:
    """How long a writer waits for the commit lock ($HEAPARCHIVE_LOCK_TIMEOUT seconds, default 600)."""
    raw = os.environ.get("HEAPARCHIVE_LOCK_TIMEOUT", "")
    try:
        return float(raw) if raw else 600.0
    except ValueError:
        raise ArchiveError(f"HEAPARCHIVE_LOCK_TIMEOUT: expected a number of seconds. Got {raw!r} instead.") from None


def _empty_root() -> zarr.Group:
    """The root of an archive that has no commit beyond the repository's first one."""
    root = zarr.open_group(zarr.storage.MemoryStore(), mode="w")
    root.require_group("runs")
    return root


_SETTLE = {"registered": False}


def _let_icechunk_threads_settle() -> None:
    """At exit, give icechunk's tokio threads a moment to finish their last call into Python.

    A worker thread that completes a store call wakes zarr's event loop with
    `call_soon_threadsafe`, which releases the GIL inside `socket.send`; if the
    main thread meanwhile returns and the interpreter starts finalising, the
    worker cannot take the GIL back and the process dies with SIGABRT (exit
    134) after all its work is done — about one CLI run in ten here. Sleeping
    briefly in an atexit handler (which runs before finalisation, and before
    zarr's own loop cleanup, atexit being last-in first-out) lets it finish."""
    time.sleep(0.05)


def _storage(ic, loc: Location):
    """The icechunk storage of a location: its local folder, or its S3 prefix
    (settings from the AWS_* variables; see archive.location)."""
    if loc.local is not None:
        return ic.local_filesystem_storage(str(loc.repo_path))
    endpoint = os.environ.get("AWS_ENDPOINT_URL") or os.environ.get("HEAPARCHIVE_S3_ENDPOINT")
    return ic.s3_storage(
        bucket=loc.bucket, prefix=loc.prefix or "", from_env=True, endpoint_url=endpoint,
        allow_http=bool(endpoint and endpoint.startswith("http://")), force_path_style=bool(endpoint),
        region=os.environ.get("AWS_REGION") or os.environ.get("AWS_DEFAULT_REGION") or ("us-east-1" if endpoint else None))


def _icechunk():
    import icechunk

    icechunk.set_logs_filter(os.environ.get("HEAPARCHIVE_ICECHUNK_LOG", "error"))
    if not _SETTLE["registered"]:
        import atexit

        atexit.register(_let_icechunk_threads_settle)
        _SETTLE["registered"] = True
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
        """Open the archive at `where`; with create=True make it (and its layout) when missing.

        A creation killed half-way (a repository folder without refs: nothing was
        ever committed) is cleared and done again; a repository whose first
        heaparchive commit never happened gets it now."""
        loc = where if isinstance(where, Location) else parse_location(where)
        ic = _icechunk()
        if loc.local is not None and loc.local.is_file():
            raise InputError(f"--archive {loc.local}: is a file, not an archive folder "
                             "(an archive is the folder `ingest` creates)")
        if loc.local is not None and not loc.exists():
            if not create:
                raise NotFoundError(f"no archive at {loc.local} (ingest a run to create one, or pass --archive)")
            check_creatable(loc)
            loc.local.mkdir(exist_ok=True)
            with _lock.exclusive(loc.lock_path, _lock_timeout(), what=str(loc.local)):
                if not loc.exists():
                    if loc.repo_path.exists():
                        _clear_interrupted_creation(loc.repo_path)
                    try:
                        repo = ic.Repository.create(_storage(ic, loc))
                    except Exception as e:
                        raise ArchiveError(f"archive: cannot create {loc.url}: {_first_line(e)}") from None
                    arch = cls(loc, repo)
                    arch._init_layout_locked()
                    return arch
        try:
            storage = _storage(ic, loc)
            if loc.local is None and not create and not ic.Repository.exists(storage):
                raise NotFoundError(f"no archive at {loc.url} (ingest a run to create one, or check the bucket, "
                                    "prefix and AWS_* settings)")
            repo = cls._open_or_create_remote(ic, storage) if (create and loc.local is None) else \
                ic.Repository.open(storage)
        except NotFoundError:
            raise
        except Exception as e:  # icechunk raises its own error types
            hint = "" if loc.local is not None else \
                " (check that the bucket exists, the AWS_* credentials and AWS_ENDPOINT_URL)"
            raise ArchiveError(f"archive: cannot open {loc.url}: {_first_line(e)}{hint}") from None
        arch = cls(loc, repo)
        if create:
            arch._init_layout_if_missing()
        return arch

    @staticmethod
    def _open_or_create_remote(ic, storage, attempts: int = 5):
        """Two writers creating the same object-store archive at once: one creates, the other opens."""
        for attempt in range(attempts):
            try:
                return ic.Repository.open_or_create(storage)
            except Exception:
                if attempt == attempts - 1:
                    raise
                time.sleep(random.uniform(0.05, 0.2))
                if ic.Repository.exists(storage):
                    try:
                        return ic.Repository.open(storage)
                    except Exception:
                        continue
        raise AssertionError("unreachable")  # pragma: no cover

    @staticmethod
    def _layout_attrs() -> dict:
        return {"heaparchive": {"layout_version": LAYOUT_VERSION, "created_by": __version__}, "sha256_index": {}}

    def _init_layout_locked(self) -> None:
        """First heaparchive commit of a new local repository (the caller holds the lock)."""
        session = self._repo.writable_session(BRANCH)
        root = zarr.open_group(session.store, mode="a")
        root.attrs.update(self._layout_attrs())
        root.require_group("runs")
        session.commit("Create heaparchive archive", metadata=self._commit_meta("init"))

    def has_layout(self) -> bool:
        return "heaparchive" in self.read().root.attrs

    def _init_layout_if_missing(self) -> None:
        if self.has_layout():
            return

        def init(root: zarr.Group) -> None:
            if "heaparchive" not in root.attrs:
                root.attrs.update(self._layout_attrs())
                root.require_group("runs")

        self.write("Create heaparchive archive", init, command="init")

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
        try:
            root = zarr.open_group(session.store, mode="r")
        except zarr.errors.GroupNotFoundError:  # a repository with no heaparchive commit yet
            root = _empty_root()
        return View(root, sid, ref or BRANCH)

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

    def diff(self, old: str, new: str | None = None) -> dict[str, set[str]]:
        """Paths changed between two versions (REFs): new/updated/deleted groups and arrays, chunks."""
        a, _ = self.resolve(old)
        b, _ = self.resolve(new)
        d = self._repo.diff(from_snapshot_id=a, to_snapshot_id=b)
        return {"new_groups": set(d.new_groups), "new_arrays": set(d.new_arrays),
                "updated_groups": set(d.updated_groups), "updated_arrays": set(d.updated_arrays),
                "deleted_groups": set(d.deleted_groups), "deleted_arrays": set(d.deleted_arrays),
                "updated_chunks": set(d.updated_chunks)}

    def tags(self) -> dict[str, str]:
        return {t: self._repo.lookup_tag(t) for t in sorted(self._repo.list_tags())}

    def create_tag(self, name: str, ref: str | None = None) -> str:
        if name in self._repo.list_tags():
            raise ArchiveError(f"tag {name!r} already exists (tags are immutable); choose another name")
        sid, _ = self.resolve(ref)
        try:
            self._repo.create_tag(name, sid)
        except Exception as e:
            if _space.is_out_of_space(e):
                raise OutOfSpaceError(_space.message(f"tag {name}", self.location.local or self.location.url,
                                                     needed=4096, unchanged="no tag was made")) from None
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

    def _commit(self, session, message: str, meta: dict) -> str:
        ic = _icechunk()
        if self.location.local is None:
            return session.commit(message, metadata=meta, rebase_with=ic.BasicConflictSolver())
        return session.commit(message, metadata=meta)

    @contextmanager
    def transaction(self, message: str, *, command: str, lock_timeout_s: float | None = None,
                    needs_bytes: int | None = None, **metadata: Any) -> Iterator[zarr.Group]:
        """Write on the tip of main and commit once, under the cross-process lock.

        The caller writes into the yielded root group. Before the commit, the
        catalog entries of the runs it changed are brought up to date in the same
        commit (`catalog.refresh_changed`). Nothing is committed if it
        raises or if it changed nothing; the commit's snapshot id is then in
        `self.last_commit` (None when nothing was written). On object storage a
        conflicting concurrent commit raises ArchiveError: use `write` there,
        which runs the body again on the new tip. A full disk (in the body or the commit) becomes an
        OutOfSpaceError naming `message` and the room it needed (`needs_bytes`, when the caller
        knows it); on a local archive the chunks it had written are collected at once."""
        self.last_commit: str | None = None
        ic = _icechunk()
        timeout = _lock_timeout() if lock_timeout_s is None else lock_timeout_s
        with _lock.exclusive(self.location.lock_path, timeout, what=str(self.location.url)):
            session = self._repo.writable_session(BRANCH)
            try:
                root = zarr.open_group(session.store, mode="a")
                yield root
                if not session.has_uncommitted_changes:
                    return
                _catalog.refresh_changed(root, _changed_paths(session.status()))
                try:
                    self.last_commit = self._commit(session, message, self._commit_meta(command, **metadata))
                except (ic.ConflictError, ic.RebaseFailedError) as e:
                    raise ArchiveError(f"commit conflict on {self.location.url}: {_first_line(e)}") from None
            except Exception as e:
                if isinstance(e, OutOfSpaceError) or not _space.is_out_of_space(e):
                    raise
                del session
                raise OutOfSpaceError(self._out_of_space(message, needs_bytes)) from None

    def _out_of_space(self, message: str, needs_bytes: int | None) -> str:
        """The line of a write the disk had no room for, after its chunks are collected (local archives,
        under the commit lock, where no other writer has chunks in flight: `collect_unreferenced`).
        On an object store they stay for the next `gc`."""
        left = "the archive is unchanged"
        if self.location.local is None:
            return _space.message(message, self.location.url, needed=needs_bytes,
                                  unchanged=left + " (`heaparchive gc` removes the chunks it had written)")
        try:
            self.collect_unreferenced()
        except Exception:  # noqa: BLE001 - the write's failure is the news; the next gc collects them
            left += " (its chunks stay until the next `heaparchive gc`)"
        return _space.message(message, self.location.local, needed=needs_bytes, unchanged=left)

    def collect_unreferenced(self) -> int:
        """Delete every stored object no snapshot refers to (chunks of writes that never committed),
        whatever its age; the bytes freed. Local archives only: it takes the commit lock, so no
        writer has uncommitted chunks in flight while it runs."""
        if self.location.local is None:
            raise ArchiveError("collect_unreferenced: only for local archives (an object store has no commit lock)")
        with _lock.exclusive(self.location.lock_path, _lock_timeout(), what=str(self.location.url)):
            summary = self._repo.garbage_collect(_after_now())
        return int(summary.bytes_deleted)

    def write(self, message: str, body: Callable[[zarr.Group], T], *, command: str, attempts: int = 8,
              **metadata: Any) -> T:
        """Run `body(root)` on the tip of main and commit what it wrote; return what it returned.

        Local archives: once, under the cross-process lock. Object stores: a
        concurrent commit that cannot be rebased (e.g. both touched the root
        attributes) makes us run `body` again on the new tip, up to `attempts`
        times, so `body` must decide from what it finds (it is given the tip)."""
        for attempt in range(attempts):
            try:
                with self.transaction(message, command=command, **metadata) as root:
                    out = body(root)
                return out
            except ArchiveError as e:
                if self.location.local is not None or "commit conflict" not in str(e) or attempt == attempts - 1:
                    raise
                time.sleep(random.uniform(0.05, 0.3) * (attempt + 1))
        raise AssertionError("unreachable")  # pragma: no cover

    # ---- maintenance -----------------------------------------------------------
    def _reachable(self) -> dict[str, Version]:
        """Every snapshot reachable from a branch or a tag."""
        out: dict[str, Version] = {}
        tips = [self._repo.lookup_branch(b) for b in self._repo.list_branches()] + list(self.tags().values())
        for tip in tips:
            for info in self._repo.ancestry(snapshot_id=tip):
                if info.id in out:
                    break
                out[info.id] = Version(info.id, info.message, info.written_at.astimezone(dt.timezone.utc).isoformat(),
                                       dict(info.metadata or {}))
        return out

    def expire_and_gc(self, older_than: dt.datetime, *, dry_run: bool) -> dict:
        """Expire snapshots older than `older_than` that no tag or branch points at, then GC.

        Tagged snapshots and branch tips stay readable with all their data; the
        history of main keeps its tip and the repository's first snapshot. Runs
        under the commit lock, so no writer's uncommitted chunks can be collected; on a
        local archive (where every writer takes that lock) the objects no snapshot refers
        to, such as the chunks of a write that failed, go whatever their age. On an object
        store, where writers take no lock, only those older than `older_than` go."""
        with _lock.exclusive(self.location.lock_path, _lock_timeout(), what=str(self.location.url)):
            before = self._reachable()
            keep = set(self.tags().values()) | {self._repo.lookup_branch(b) for b in self._repo.list_branches()}
            roots = {v.id for v in before.values() if not v.metadata and v.message == "Repository initialized"}
            collect_before = older_than if self.location.local is None else _after_now()
            if dry_run:
                candidates = sorted(i for i, v in before.items() if dt.datetime.fromisoformat(v.time) < older_than
                                    and i not in keep and i not in roots)
                summary = self._repo.garbage_collect(collect_before, dry_run=True)
                return {"dry_run": True, "expire_candidates": candidates, "kept_tags": self.tags(),
                        "chunks_deleted": summary.chunks_deleted, "bytes_deleted": summary.bytes_deleted,
                        "note": "chunk and byte counts are for data unreferenced now, before expiring"}
            self._repo.expire_snapshots(older_than)
            summary = self._repo.garbage_collect(collect_before)
            after = self._reachable()
        return {"dry_run": False, "expired": sorted(set(before) - set(after)), "kept_tags": self.tags(),
                "chunks_deleted": summary.chunks_deleted, "bytes_deleted": summary.bytes_deleted}


def _clear_interrupted_creation(repo_path) -> None:
    """Remove what a killed `Repository.create` left (no refs yet, at most the initial snapshot).

    Anything more (chunks, several snapshots) without refs is a damaged
    archive, not an unfinished one: refuse to touch it."""
    files = [p for p in repo_path.rglob("*") if p.is_file()]
    unfinished = all(p.parent.name == "snapshots" and p.parent.parent == repo_path for p in files) and len(files) <= 1
    if not unfinished:
        raise ArchiveError(f"archive: {repo_path} holds data but no refs (damaged, or not an icechunk repository); "
                           "not touching it — restore it from a backup or move it away")
    shutil.rmtree(repo_path)


def _changed_paths(diff) -> set[str]:
    """Every node path an uncommitted session changed (groups, arrays, chunks)."""
    return (set(diff.new_groups) | set(diff.new_arrays) | set(diff.updated_groups) | set(diff.updated_arrays)
            | set(diff.deleted_groups) | set(diff.deleted_arrays) | set(diff.updated_chunks))


def _after_now() -> dt.datetime:
    """A cut-off every stored object is older than (a minute ahead: clocks of file systems lag)."""
    return dt.datetime.now(dt.timezone.utc) + dt.timedelta(minutes=1)


def _first_line(e: BaseException) -> str:
    text = str(e).strip()
    for line in text.splitlines():
        line = line.strip(" |x`-")
        if line:
            return line[:200]
    return type(e).__name__
