"""Scheduled reprocessing helpers: one reprocess at a time per archive.

Overlapping cron runs must not double the work: the second finds the
`reprocess.lock` taken and exits 0 saying so (it does not wait). The lock is
an flock (dropped when its holder dies). For an s3:// archive it is a file
in the local cache, so it keeps apart reprocess runs of one machine only;
their commits are safe anyway (see pipeline.process.commit_products).
"""

from __future__ import annotations

from contextlib import contextmanager
from pathlib import Path
from typing import Iterator

from .archive import lock
from .archive.location import Location


@contextmanager
def single_instance(loc: Location) -> Iterator[bool]:
    path = (loc.local / "reprocess.lock") if loc.local is not None else loc.cache_dir / "reprocess.lock"
    with lock.try_exclusive(Path(path)) as got:
        yield got
