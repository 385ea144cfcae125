"""A cross-process lock around every commit on a local archive.

icechunk's local-filesystem storage is not safe for concurrent commits (two
can both report success while one is lost), so every writer takes an
exclusive `flock` on `heaparchive.lock` from opening its writable session to
its commit. The kernel drops the lock when the process dies (kill -9 too).
"""

from __future__ import annotations

import fcntl
import os
import time
from contextlib import contextmanager
from pathlib import Path
from typing import Iterator

from ..errors import ArchiveError


@contextmanager
def exclusive(path: Path | None, timeout_s: float = 600.0, *, what: str = "the archive") -> Iterator[None]:
    """Hold an exclusive lock on `path` (no-op when None). Waits up to timeout_s."""
    if path is None:
        yield
        return
    path.parent.mkdir(parents=True, exist_ok=True)
    fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o666)
    try:
        deadline = time.monotonic() + timeout_s
        delay = 0.01
        while True:
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
                break
            except BlockingIOError:
                if time.monotonic() > deadline:
                    raise ArchiveError(f"timed out after {timeout_s:.0f} s waiting for the lock on {what} ({path})") from None
                time.sleep(delay)
                delay = min(delay * 1.5, 0.25)
        try:
            yield
        finally:
            fcntl.flock(fd, fcntl.LOCK_UN)
    finally:
        os.close(fd)


@contextmanager
def try_exclusive(path: Path) -> Iterator[bool]:
    """Take the lock if free; yield whether we got it (never waits)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o666)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            yield False
            return
        try:
            yield True
        finally:
            fcntl.flock(fd, fcntl.LOCK_UN)
    finally:
        os.close(fd)
