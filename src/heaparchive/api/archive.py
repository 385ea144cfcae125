"""`open_archive` and `Archive`: the archive as a notebook user holds it.

Like icechunk's `Repository.open` / `readonly_session`, opening names a version once: every read
of an `Archive` sees that one snapshot (`snapshot`), so a run listed is a run that can be read.
An archive opened for writing (``mode="w"``) follows the tip of `main`: after each write it reads
the new version. The writes are the CLI's operations (`heaparchive.operations`,
`heaparchive.pipeline.process`) with their guarantees: one commit each under the archive's lock,
nothing half-written, bad input refused in one line (the `heaparchive.errors` tree) with the
archive unchanged.

This module imports neither pandas nor xarray at its top: `heaparchive show` goes through it.
"""

from __future__ import annotations

import datetime as dt
import os
from pathlib import Path
from typing import TYPE_CHECKING, Callable

from ..errors import InputError, ReadOnlyError

if TYPE_CHECKING:  # pragma: no cover
    import pandas as pd

    from ..archive.repo import Version, View
    from ..operations.ingest import IngestResult
    from .comparison import Comparison
    from .run import Run

__all__ = ["Archive", "open_archive"]

MODES = ("r", "w")


def open_archive(path: str | os.PathLike | None = None, *, at: str | None = None, mode: str = "r") -> "Archive":
    """Open the archive at `path` (a folder or ``s3://bucket/prefix``; default ``$HEAPARCHIVE_ARCHIVE``,
    else ``./heap-archive``), read at version `at` (a tag, a branch or a snapshot id; default: the latest).

    ``mode="r"`` (the default) reads only: a write raises :class:`~heaparchive.errors.ReadOnlyError`.
    ``mode="w"`` also writes; it reads the latest version (no `at`) and may name an archive that does
    not exist yet (the first :meth:`Archive.ingest` creates it). A missing archive or version raises
    :class:`~heaparchive.errors.NotFoundError`."""
    if mode not in MODES:
        raise InputError(f"open_archive: mode must be 'r' or 'w', got {mode!r}")
    if mode == "w" and at is not None:
        raise InputError(f"open_archive: at={at!r} reads a fixed version and writes go to the latest: "
                         "open with mode='w' and no at= to write")
    arch = Archive(path, at=at, writable=mode == "w")
    if mode == "r":
        arch._view()  # a missing archive or version fails here, in one line
    return arch


class Archive:
    """An archive at one version: its catalog (:meth:`runs`), its runs (:meth:`run`), the comparison
    of its fixed-h and variable-h runs (:meth:`compare`), its history and, opened with ``mode="w"``,
    its writes. Made by :func:`open_archive`."""

    def __init__(self, path: str | os.PathLike | None, *, at: str | None = None, writable: bool = False):
        self._path = path
        self._at = at
        self.writable = writable
        self._repo_cache = None
        self._view_cache: "View | None" = None

    def __repr__(self) -> str:
        mode = "w" if self.writable else "r"
        return f"<heaparchive.Archive {self.location!r} at {self._at or 'latest'} (mode {mode!r})>"

    # ---- where and which version ---------------------------------------------------------
    @property
    def location(self) -> str:
        """The archive's folder or s3:// URL."""
        from ..archive.location import parse_location

        loc = parse_location(self._path)
        return str(loc.local) if loc.local is not None else loc.url

    @property
    def snapshot(self) -> str:
        """The snapshot id every read of this object sees."""
        return self._view().snapshot

    def _repo(self):
        if self._repo_cache is None:
            from ..archive.repo import Archive as Repository

            self._repo_cache = Repository.open(self._path)
        return self._repo_cache

    def _view(self) -> "View":
        if self._view_cache is None:
            self._view_cache = self._repo().read(self._at)
        return self._view_cache

    def at(self, ref: str) -> "Archive":
        """The same archive, read-only, at version `ref` (a tag, a branch or a snapshot id)."""
        return open_archive(self._path, at=ref)

    # ---- reading -------------------------------------------------------------------------
    def rows(self, where: str | None = None) -> list[dict]:
        """The catalog as the ``runs --json`` rows (one dict per run, in run-id order); `where` selects
        with the ``--where`` expression language (``'mode == "fixed" and quality == "ok"'``)."""
        from ..archive.query import catalog

        return catalog(self._view().root, where)

    def runs(self, where: str | None = None) -> "pd.DataFrame":
        """The catalog as a pandas DataFrame indexed by ``run_id``: one row per run, the catalog's
        columns (docs/definitions.md), their units in ``df.attrs["units"]``."""
        from ._frames import catalog_frame

        return catalog_frame(self.rows(where), self.snapshot)

    def run(self, run_id: str) -> "Run":
        """One run at this version (:class:`~heaparchive.Run`); NotFoundError when it is not there."""
        from .run import Run

        return Run(self._view(), run_id)

    def compare(self, where: str | None = None, *, include_suspect: bool = False, flux_tol: float = 0.15,
                uncertainty: str = "delta", flux_scaling: str = "per-flux") -> "Comparison":
        """``heaparchive compare``: the fixed-h runs fitted per flux group, the variable-h runs predicted
        (:class:`~heaparchive.Comparison`). Suspect runs are left out unless `include_suspect`."""
        from .comparison import compare_runs

        return compare_runs(self._view(), where, include_suspect=include_suspect, flux_tol=flux_tol,
                            uncertainty=uncertainty, flux_scaling=flux_scaling)

    def log(self, limit: int | None = None) -> "list[Version]":
        """The versions (newest first) up to this one, as `Version` records (``log --json``)."""
        return self._repo().history(self._at, limit)

    def tags(self) -> dict[str, str]:
        """Tag name -> snapshot id."""
        return self._repo().tags()

    def history(self, limit: int | None = None) -> "pd.DataFrame":
        """The versions (newest first) as a DataFrame: snapshot, time, user, command, message, tags."""
        from ._frames import history_frame

        return history_frame(self.log(limit), self.tags())

    # ---- writing: the CLI's operations ---------------------------------------------------
    def _writing(self, what: str) -> None:
        if not self.writable:
            raise ReadOnlyError(f"{what}: the archive is open read-only "
                                f"(heaparchive.open_archive({self.location!r}, mode='w') to write)")

    def _wrote(self, result):
        """After a write: read the new tip (and a repository the write may have created)."""
        self._view_cache = None
        self._repo_cache = None
        return result

    def ingest(self, video: str | os.PathLike, meta: str | os.PathLike, rig_log: str | os.PathLike | None = None, *,
               repair: bool = False, dataset: str | None = None) -> "IngestResult":
        """``heaparchive ingest``: validate a run's inputs and store them bit-exact in one commit
        (creating the archive on the first run). A run already there is not written again."""
        self._writing("ingest")
        from ..operations.ingest import ingest

        return self._wrote(ingest(self._path, video, meta, rig_log, repair=repair, dataset=dataset))

    def ingest_folder(self, folder: str | os.PathLike, *, on_run: Callable[[dict], None] | None = None) -> dict:
        """``heaparchive ingest FOLDER``: every run found by file stem, one commit each."""
        self._writing("ingest")
        from ..operations.ingest import ingest_folder

        return self._wrote(ingest_folder(self._path, Path(folder), on_run=on_run))

    def process(self, run_ids: list[str] | None = None, *, pipeline: str = "standard", workers: int = 1,
                scheduler: str | None = None, force: bool = False, progress_factory=None) -> list:
        """``heaparchive process``: bring `run_ids` (all runs when None) up to date with `pipeline`
        (a name or a .toml file); one commit per processed run. Returns one report per run."""
        self._writing("process")
        from ..pipeline.process import process
        from ..pipeline.spec import load_spec

        spec = load_spec(pipeline)
        ids = None if run_ids is None else [run_ids] if isinstance(run_ids, str) else list(run_ids)
        return self._wrote(process(self._path, ids, spec, workers=workers, scheduler=scheduler, force=force,
                                   progress_factory=progress_factory))

    def reprocess(self, *, pipeline: str = "standard", force: bool = False, dry_run: bool = False,
                  workers: int = 1, scheduler: str | None = None, progress_factory=None):
        """``heaparchive reprocess``: every stale run brought up to date, one reprocess at a time."""
        self._writing("reprocess")
        from ..operations.reprocess import reprocess
        from ..pipeline.spec import load_spec

        return self._wrote(reprocess(self._path, load_spec(pipeline), force=force, dry_run=dry_run,
                                     workers=workers, scheduler=scheduler, progress_factory=progress_factory))

    def amend(self, run_id: str, *, meta: str | os.PathLike | None = None,
              rig_log: str | os.PathLike | None = None):
        """``heaparchive amend``: a run's metadata and/or rig log replaced in one new commit."""
        self._writing("amend")
        from ..operations.amend import amend

        return self._wrote(amend(self._path, run_id, meta_path=meta, rig_log_path=rig_log))

    def tag(self, name: str, at: str | None = None) -> str:
        """``heaparchive tag``: name version `at` (default: the latest) `name`; returns its snapshot id.
        Tags are immutable: reusing a name is refused."""
        self._writing("tag")
        from ..operations.versions import check_tag_name, tag

        check_tag_name(name)  # before the archive is opened: a bad name is refused whatever the archive
        return self._wrote(tag(self._repo(), name, at))

    def gc(self, older_than_days: float = 30.0, *, dry_run: bool = False) -> dict:
        """``heaparchive gc``: expire untagged snapshots older than `older_than_days`, delete their chunks."""
        self._writing("gc")
        from ..operations.versions import gc

        return self._wrote(gc(self._repo(), older_than_days, dry_run=dry_run,
                              now=dt.datetime.now(dt.timezone.utc)))
