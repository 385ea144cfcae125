"""Whether the compiled kernels are in numba's on-disk cache, so that `process` can say, before the
first measurement on a machine, that it is about to compile them (about half a minute, once).

numba compiles a `cache=True` function at its first call (or its module's import, for the ones with a
signature) and writes an index (`<module>.<function>-<line>.py311.nbi`) next to its module's source in
`__pycache__`, or under $NUMBA_CACHE_DIR or the user's cache when that folder is not writable; an index
older than its source is not used. This looks for those files without importing numba (which would
compile them): a module without an index newer than its source will be compiled.
"""

from __future__ import annotations

import os
from pathlib import Path

#: the measurement's compiled modules (package-relative), each checked for an index of its own
KERNEL_MODULES = ("measure/_scan.py", "measure/_series.py", "measure/_profile.py", "measure/_median.py",
                  "measure/_tracked.py", "measure/_edge_scores.py", "measure/_drift.py", "analysis/_field.py",
                  "analysis/_steps.py")


def _places(source: Path) -> list[Path]:
    """Where numba keeps the module's index: only under $NUMBA_CACHE_DIR when it is set, else in
    `__pycache__` beside the source or (not writable) the user's cache."""
    given = os.environ.get("NUMBA_CACHE_DIR")
    roots = [Path(given)] if given else [Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "numba"]
    under = [d for r in roots if r.is_dir() for d in r.iterdir() if d.is_dir() and d.name.startswith(source.parent.name)]
    return under if given else [source.parent / "__pycache__", *under]


def _indexed(source: Path) -> bool:
    """An index of one of the module's functions, newer than the source, where numba looks for it."""
    mtime = source.stat().st_mtime
    return any(f.stat().st_mtime >= mtime for p in _places(source) if p.is_dir() for f in p.glob(f"{source.stem}.*.nbi"))


def modules_to_compile() -> list[str]:
    """The compiled modules numba will compile at this process's first measurement ([]: all cached)."""
    pkg = Path(__file__).resolve().parent.parent
    return [m for m in KERNEL_MODULES if (pkg / m).is_file() and not _indexed(pkg / m)]
