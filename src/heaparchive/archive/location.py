"""Where an archive lives: a local folder or an object-store prefix.

A local archive is a folder we own: `icechunk/` (the repository),
`heaparchive.lock` (the cross-process commit lock), `reprocess.lock` (one
scheduled reprocess at a time) and `cache/` (raw videos extracted for
decoding). An `s3://bucket/prefix` archive is the icechunk repository itself;
its commits rely on icechunk's conflict detection, and its cache is local
(`$HEAPARCHIVE_CACHE`, else `$XDG_CACHE_HOME/heaparchive/...`).

S3 settings come from the usual AWS variables (AWS_ACCESS_KEY_ID,
AWS_SECRET_ACCESS_KEY, AWS_SESSION_TOKEN, AWS_REGION / AWS_DEFAULT_REGION,
AWS_PROFILE...) and AWS_ENDPOINT_URL (or HEAPARCHIVE_S3_ENDPOINT) for
S3-compatible servers (MinIO, Ceph...), which then use path-style addressing.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import tempfile
import time
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Iterator

from ..errors import ArchiveError

ENV_VAR = "HEAPARCHIVE_ARCHIVE"
CACHE_ENV_VAR = "HEAPARCHIVE_CACHE"
DEFAULT = "./heap-archive"
TMP_PREFIX = ".tmp-"
#: a scratch folder with no `.owner` file (being set up, or not made by `scratch`) is
#: a leftover once it is this old (s); one with a free `.owner` lock is one at once
STALE_UNOWNED_S = 3600.0


@dataclass(frozen=True)
class Location:
    url: str
    local: Path | None  # the archive folder for local archives
    bucket: str | None = None
    prefix: str | None = None

    @property
    def repo_path(self) -> Path:
        assert self.local is not None
        return self.local / "icechunk"

    @property
    def lock_path(self) -> Path | None:
        return None if self.local is None else self.local / "heaparchive.lock"

    @property
    def cache_dir(self) -> Path:
        """Where raw videos are extracted for decoding. $HEAPARCHIVE_CACHE moves it (e.g. to a folder that
        the workers of a Dask cluster share); each archive gets its own subfolder there."""
        name = f"{self.bucket}-{(self.prefix or '').replace('/', '_')}" if self.local is None else \
            "local-" + hashlib.sha256(str(self.local).encode()).hexdigest()[:16]
        override = os.environ.get(CACHE_ENV_VAR)
        if override:
            return Path(override).expanduser().absolute() / name
        if self.local is not None:
            return self.local / "cache"
        return Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "heaparchive" / name

    def exists(self) -> bool:
        if self.local is not None:
            return (self.repo_path / "repo").exists() or (self.repo_path / "refs").exists()
        return True  # decided by opening it


def parse_location(value: str | os.PathLike | None) -> Location:
    """`--archive` value (or $HEAPARCHIVE_ARCHIVE, or ./heap-archive) as a Location."""
    raw = str(value) if value not in (None, "") else os.environ.get(ENV_VAR) or DEFAULT
    if raw.startswith("s3://"):
        rest = raw[5:].strip("/")
        if not rest:
            raise ArchiveError(f"archive: {raw!r} names no bucket (expected s3://bucket/prefix)")
        bucket, _, prefix = rest.partition("/")
        return Location(raw, None, bucket, prefix)
    if "://" in raw:
        raise ArchiveError(f"archive: unsupported location {raw!r} (expected a folder or s3://bucket/prefix)")
    return Location(raw, Path(raw).expanduser().absolute())


def check_creatable(loc: Location) -> None:
    """Refuse to create an archive where it cannot or should not go."""
    if loc.local is None:
        return
    p = loc.local
    if p.exists() and not p.is_dir():
        raise ArchiveError(f"archive: {p} exists and is not a folder")
    if not p.parent.is_dir():
        raise ArchiveError(f"archive: cannot create {p}: folder {p.parent} does not exist")
    if p.is_dir() and any(p.iterdir()) and not loc.exists():
        foreign = sorted(x.name for x in p.iterdir() if x.name not in ("icechunk", "heaparchive.lock", "reprocess.lock", "cache"))
        if foreign:
            raise ArchiveError(f"archive: {p} is a non-empty folder that is not a heaparchive archive")
    if not os.access(p if p.exists() else p.parent, os.W_OK):
        raise ArchiveError(f"archive: no permission to write in {p if p.exists() else p.parent}")


@contextmanager
def scratch(loc: Location) -> Iterator[Path]:
    """A temporary folder in the cache (same filesystem, for atomic renames), removed on exit.

    While in use the folder's `.owner` file is `flock`ed by this process: the
    file is locked under a temporary name and then renamed into place, so an
    `.owner` that is not locked means its process is gone (killed) and the
    folder can go at once (`clean_stale_scratch`, run before each new one)."""
    import fcntl

    base = loc.cache_dir
    base.mkdir(parents=True, exist_ok=True)
    clean_stale_scratch(base)
    tmp = Path(tempfile.mkdtemp(prefix=TMP_PREFIX, dir=base))
    fd = None
    try:
        fd = os.open(tmp / ".owner.new", os.O_RDWR | os.O_CREAT, 0o644)
        fcntl.flock(fd, fcntl.LOCK_EX)
        os.rename(tmp / ".owner.new", tmp / ".owner")
        yield tmp
    finally:
        if fd is not None:
            os.close(fd)
        shutil.rmtree(tmp, ignore_errors=True)


def clean_stale_scratch(base: Path) -> list[Path]:
    """Remove `.tmp-*` folders that no live process owns (left by a kill); return them."""
    from . import lock

    removed = []
    try:
        entries = [p for p in base.iterdir() if p.name.startswith(TMP_PREFIX)]
    except OSError:
        return removed
    now = time.time()
    for p in entries:
        try:
            owner = p / ".owner"
            if owner.exists():
                if lock.is_held_elsewhere(owner):
                    continue
            elif now - p.lstat().st_mtime < STALE_UNOWNED_S:  # being created right now, or not ours to judge
                continue
            if p.is_dir() and not p.is_symlink():
                shutil.rmtree(p, ignore_errors=True)
            else:
                p.unlink(missing_ok=True)
            removed.append(p)
        except OSError:
            continue
    return removed


def scratch_dir(loc: Location) -> Path:
    """A temporary folder on the same filesystem as the cache (for atomic renames). Prefer `scratch`."""
    base = loc.cache_dir
    base.mkdir(parents=True, exist_ok=True)
    return Path(tempfile.mkdtemp(prefix=TMP_PREFIX, dir=base))
