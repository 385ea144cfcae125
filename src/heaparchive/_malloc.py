"""Keep glibc's allocator from holding on to freed frame buffers.

Every decoding task has its own decoder, whose pool of frame buffers (about a
megabyte each at 1024x768) is allocated in the decoding threads. glibc gives
each new thread an arena of its own (up to 8 per core) and keeps what is freed
there for reuse, so with new decoding threads per task the peak RSS of a run
crept up with the number of tasks (up to +140 MB over 9000 frames; see
docs/benchmarks.md). Two remedies, both no-ops where the C library is not glibc:
`limit_arenas` at program start (the CLI and the bench worker call it) and
`trim` after each task.
"""

from __future__ import annotations

import ctypes

__all__ = ["limit_arenas", "trim"]

_M_ARENA_MAX = -8  # mallopt parameter (malloc.h)


def _libc():
    try:
        return ctypes.CDLL("libc.so.6")
    except OSError:  # not glibc (macOS, musl)
        return None


_LIBC = _libc()


def limit_arenas(n: int = 2) -> bool:
    """At most `n` malloc arenas for the process; call before threads start.
    True when glibc took the setting."""
    if _LIBC is not None and hasattr(_LIBC, "mallopt"):
        return _LIBC.mallopt(_M_ARENA_MAX, int(n)) == 1
    return False


def trim() -> bool:
    """Return freed memory of every arena to the OS (malloc_trim(0)). True
    when glibc ran it (whether or not it found memory to release)."""
    if _LIBC is not None and hasattr(_LIBC, "malloc_trim"):
        _LIBC.malloc_trim(0)
        return True
    return False
