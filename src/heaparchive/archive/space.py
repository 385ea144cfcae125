"""Running out of disk space: how a full disk is recognised, and the one line that says so.

A full disk shows up as an OSError (ENOSPC, or EDQUOT over a quota) from our own file
writes, and as an `IcechunkError` whose text ends in "No space left on device (os error
28)" from the archive's store, naming the chunk key it was writing. Both become an
`OutOfSpaceError` naming what was being written, where, and how much room it needed
(or that it needed more than was free), so that every writing command ends on one line.
"""

from __future__ import annotations

import errno
import re
import shutil
from contextlib import contextmanager
from pathlib import Path
from typing import Iterator

from ..errors import OutOfSpaceError

_CODES = {errno.ENOSPC, getattr(errno, "EDQUOT", errno.ENOSPC)}
_TEXTS = ("No space left on device", "os error 28", "Disk quota exceeded", "os error 122")
_KEY = re.compile(r'key="([^"]+)"')


def is_out_of_space(e: BaseException) -> bool:
    """True for a full disk or quota: ENOSPC/EDQUOT, or icechunk's text for them."""
    if isinstance(e, OutOfSpaceError):
        return True
    if isinstance(e, OSError) and e.errno in _CODES:
        return True
    text = str(e)
    return any(t in text for t in _TEXTS)


def store_key(e: BaseException) -> str | None:
    """The archive key icechunk was writing when it failed (`runs/x/raw/video/c/0`), if it says."""
    m = _KEY.search(str(e))
    return m.group(1) if m else None


def free_bytes(path: Path) -> int | None:
    """Free bytes on the file system of `path` (its nearest existing folder); None when unknown."""
    p = Path(path).absolute()
    while not p.exists() and p != p.parent:
        p = p.parent
    try:
        return int(shutil.disk_usage(p).free)
    except OSError:
        return None


def size_text(n: int | None) -> str:
    if n is None:
        return "?"
    for unit, scale in (("GB", 1 << 30), ("MB", 1 << 20), ("KB", 1 << 10)):
        if n >= scale:
            return f"{n / scale:.1f} {unit}"
    return f"{n} bytes"


def message(what: str, where: Path | str, *, needed: int | None = None,
            unchanged: str = "the archive is unchanged") -> str:
    """The one line: what was being written, where, the room it needed against the room free
    (`where` a folder, or an object store's address, whose free room is not known)."""
    free = free_bytes(where) if isinstance(where, Path) else None
    room = (f"it needs about {size_text(needed)}, {size_text(free)} free" if needed is not None
            else f"it needed more than the {size_text(free)} free")
    return f"{what}: out of space on the disk of {where} ({room}); {unchanged}. Free some room and run it again"


def check_room(where: Path, needed: int, what: str) -> None:
    """Refuse at once (before writing anything) when the file system of `where` has less than `needed`
    bytes free; nothing is refused where the free space cannot be told."""
    free = free_bytes(where)
    if free is not None and free < needed:
        raise OutOfSpaceError(message(what, where, needed=needed, unchanged="nothing was written"))


@contextmanager
def translated(what: str, where: Path, *, needed: int | None = None,
               unchanged: str = "nothing was written") -> Iterator[None]:
    """Turn a full disk inside the block into an OutOfSpaceError (after the block's own clean-up ran)."""
    try:
        yield
    except OutOfSpaceError:
        raise
    except Exception as e:
        if not is_out_of_space(e):
            raise
        raise OutOfSpaceError(message(what, where, needed=needed, unchanged=unchanged)) from None
