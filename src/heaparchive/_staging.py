"""Staging folders for outputs that are renamed into place when complete (figures, report, export).

`tempfile.mkdtemp` makes its folder mode 0700, private to its owner; an output folder is for
collaborators too, so it gets the mode a plain `mkdir` would give under the user's umask.
"""

from __future__ import annotations

import os
import tempfile
import threading
from pathlib import Path

_UMASK_LOCK = threading.Lock()


def current_umask() -> int:
    """The process's umask (read by setting it and putting it back, under a lock)."""
    with _UMASK_LOCK:
        mask = os.umask(0o022)
        os.umask(mask)
    return mask


def staging_dir(outdir: Path) -> Path:
    """An empty folder beside `outdir` (same file system: the final rename is atomic), mode 0777 & ~umask."""
    tmp = Path(tempfile.mkdtemp(prefix=f".{outdir.name}.partial-", dir=outdir.parent))
    os.chmod(tmp, 0o777 & ~current_umask())
    return tmp
