"""A cross-process lock around every commit on a local archive.

icechunk's local-filesystem storage is not safe for concurrent commits (two
can both report success while one is lost), so every writer takes an
exclusive `flock` on `heaparchive.lock` from opening its writable session to
its commit. The kernel drops the lock when the process dies (kill -9 too), so
a killed writer never leaves the archive locked. The lock is re-entrant within
one thread (a writer that already holds it does not wait for itself); other
threads and processes wait. It needs a filesystem with working `flock`
(local disks; NFS only where its lock service works).
"""

from __future__ import annotations

import fcntl
import os
import threading
import time
from contextlib import contextmanager
from pathlib import Path
from typing import Iterator

from ..errors import ArchiveError


_held = threading.local()


@contextmanager
def exclusive(path: Path | None, timeout_s: float = 600.0, *, what: str = "the archive") -> Iterator[None]:
    """Hold an exclusive lock on `path` (no-op when None). Waits up to timeout_s."""
    if path is None:
        yield
        return
    key = os.path.abspath(path)
    depth = getattr(_held, "depth", None)
    if depth is None:
        depth = _held.depth = {}
    if depth.get(key):
        depth[key] += 1
        try:
            yield
        finally:
            depth[key] -= 1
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
        depth[key] = 1
        try:
            yield
        finally:
            depth[key] = 0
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


def is_held_elsewhere(path: Path) -> bool:
    """True when some other open file description holds an flock on `path`."""
    try:
        fd = os.open(path, os.O_RDWR)
    except OSError:
        return False
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            return True
        fcntl.flock(fd, fcntl.LOCK_UN)
        return False
    finally:
        os.close(fd)
