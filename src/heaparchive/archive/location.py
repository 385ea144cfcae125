"""Where an archive lives: a local folder or an object-store prefix.

A local archive is a folder we own: `icechunk/` (the repository),
`heaparchive.lock` (the cross-process commit lock) and `cache/` (raw videos
extracted for decoding). An `s3://bucket/prefix` archive is the icechunk
repository itself; its commits rely on icechunk's conflict detection.
"""

from __future__ import annotations

import os
import tempfile
from dataclasses import dataclass
from pathlib import Path

from ..errors import ArchiveError

ENV_VAR = "HEAPARCHIVE_ARCHIVE"
DEFAULT = "./heap-archive"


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
        if self.local is not None:
            return self.local / "cache"
        return Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "heaparchive" / \
            f"{self.bucket}-{(self.prefix or '').replace('/', '_')}"

    def exists(self) -> bool:
        if self.local is not None:
            return (self.repo_path / "repo").exists() or (self.repo_path / "refs").exists()
        return True  # decided by opening it

    def storage(self):
        import icechunk

        if self.local is not None:
            return icechunk.local_filesystem_storage(str(self.repo_path))
        endpoint = os.environ.get("AWS_ENDPOINT_URL") or os.environ.get("HEAPARCHIVE_S3_ENDPOINT")
        return icechunk.s3_storage(
            bucket=self.bucket, prefix=self.prefix or "", from_env=True, endpoint_url=endpoint,
            allow_http=bool(endpoint and endpoint.startswith("http://")), force_path_style=bool(endpoint),
            region=os.environ.get("AWS_REGION") or os.environ.get("AWS_DEFAULT_REGION") or ("us-east-1" if endpoint else None))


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
        foreign = sorted(x.name for x in p.iterdir() if x.name not in ("icechunk", "heaparchive.lock", "cache"))
        if foreign:
            raise ArchiveError(f"archive: {p} is a non-empty folder that is not a heaparchive archive")
    if not os.access(p if p.exists() else p.parent, os.W_OK):
        raise ArchiveError(f"archive: no permission to write in {p if p.exists() else p.parent}")


def scratch_dir(loc: Location) -> Path:
    """A temporary folder on the same filesystem as the cache (for atomic renames)."""
    base = loc.cache_dir
    base.mkdir(parents=True, exist_ok=True)
    return Path(tempfile.mkdtemp(prefix=".tmp-", dir=base))
