"""Scheduled reprocessing: bring every run up to date, one reprocess at a time per archive.

Overlapping cron runs must not double the work: the second finds the
`reprocess.lock` taken and returns at once saying so (it does not wait). The lock is
an flock (dropped when its holder dies). For an s3:// archive it is a file
in the local cache, so it keeps apart reprocess runs of one machine only;
their commits are safe anyway (see pipeline.process.commit_products).
"""

from __future__ import annotations

from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Iterator

from ..archive import lock
from ..archive.location import Location
from ..archive.repo import Archive
from ..pipeline.spec import PipelineSpec

__all__ = ["ReprocessResult", "reprocess", "single_instance"]


@contextmanager
def single_instance(loc: Location) -> Iterator[bool]:
    path = (loc.local / "reprocess.lock") if loc.local is not None else loc.cache_dir / "reprocess.lock"
    with lock.try_exclusive(Path(path)) as got:
        yield got


@dataclass(frozen=True)
class ReprocessResult:
    """What a reprocess did (or, with `dry_run`, would do).

    `plans` are the runs' plans (made under the lock, unless a dry run);
    `reports` those of the runs processed; `skipped` says why nothing was tried
    (another reprocess holds the lock), `message` why nothing was needed."""

    pipeline: str
    pipeline_sha256: str
    dry_run: bool = False
    plans: list = field(default_factory=list)
    reports: list = field(default_factory=list)
    skipped: str | None = None
    message: str | None = None

    @property
    def todo(self) -> list:
        """The plans of the runs that were (or would be) recomputed."""
        return [p for p in self.plans if p.analysis]

    @property
    def failed(self) -> list[str]:
        return [r.run_id for r in self.reports if r.status == "failed"]

    def counts(self) -> dict[str, int]:
        """processed, current (planned current, or found current when processed) and failed runs."""
        n = {k: sum(r.status == k for r in self.reports) for k in ("processed", "current", "failed")}
        n["current"] += len(self.plans) - len(self.todo)
        return n

    @property
    def exit_code(self) -> int:
        return 1 if self.failed else 0

    def to_dict(self) -> dict:
        if self.dry_run:
            return {"dry_run": True, "pipeline": self.pipeline, "pipeline_sha256": self.pipeline_sha256,
                    "plan": [{"run_id": p.run_id, "action": p.action} for p in self.plans]}
        if self.skipped is not None:
            return {"runs": [], "failed": [], "skipped": self.skipped}
        if self.message is not None:
            return {"runs": [], "failed": [], "message": self.message}
        return {"runs": [r.to_dict() for r in self.reports], "failed": self.failed,
                "pipeline": self.pipeline, "pipeline_sha256": self.pipeline_sha256}


def reprocess(archive: Archive | str | Location | None, spec: PipelineSpec, *, force: bool = False,
              dry_run: bool = False, workers: int = 1, scheduler: str | None = None,
              progress_factory: Callable | None = None) -> ReprocessResult:
    """Recompute every run whose products are not current with `spec` (every run with
    `force`), one commit per run; `dry_run` plans only. A reprocess already running
    on the archive (its lock taken) makes this one return at once, doing nothing."""
    from ..pipeline.process import plan, process

    arch = archive if isinstance(archive, Archive) else Archive.open(archive)
    base = {"pipeline": spec.name, "pipeline_sha256": spec.sha256}
    if dry_run:
        return ReprocessResult(**base, dry_run=True, plans=plan(arch, None, spec, force=force))
    with single_instance(arch.location) as got:
        if not got:
            return ReprocessResult(**base, skipped="another heaparchive reprocess is running on this archive; "
                                                   "nothing done")
        plans = plan(arch, None, spec, force=force)  # planned under the lock: a reprocess before us may have done some
        todo = [p for p in plans if p.analysis]
        if not todo:
            return ReprocessResult(**base, plans=plans,
                                   message=f"all {len(plans)} runs are current with pipeline {spec.name}; no commit made")
        reports = process(arch.location, [p.run_id for p in todo], spec, workers=workers, scheduler=scheduler,
                          force=force, progress_factory=progress_factory)
    return ReprocessResult(**base, plans=plans, reports=reports)
