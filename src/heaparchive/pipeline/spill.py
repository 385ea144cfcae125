"""Space-time products spilled to a local file as the tasks produce them.

The surface heights (frames x columns) and the wall line (frames x rows) grow
with the video; everything else per frame is a few numbers. Each task writes
its rows of these two arrays straight into a raw row-major file at rows known
before the tasks run, and returns only the small per-frame series, so the
measuring process holds one task's rows at a time whatever the frame count.
The commit then copies the file into the archive block by block
(`archive.layout` accepts anything with `read_block`).

Plain `os.pwrite` of disjoint row ranges: safe from several threads or
processes of one machine. (A distributed cluster's workers do not share the
file: the pipeline keeps the arrays in memory there.) The file is removed when
the owning `RowFile` is closed or garbage-collected.
"""

from __future__ import annotations

import os
import tempfile
import weakref

import numpy as np

__all__ = ["RowFile", "RowWindow"]


def _release(fds: list[int], path: str | None) -> None:
    """Close the write descriptors; remove the file when it is ours (`path`)."""
    while fds:
        try:
            os.close(fds.pop())
        except OSError:
            pass
    if path is not None:
        try:
            os.unlink(path)
        except FileNotFoundError:
            pass


class RowFile:
    """A (n_rows, *row_shape) array of `dtype` in a temporary file."""

    def __init__(self, n_rows: int, row_shape: tuple[int, ...], dtype, *, directory: str | None = None,
                 path: str | None = None) -> None:
        self.shape = (int(n_rows), *(int(s) for s in row_shape))
        self.dtype = np.dtype(dtype)
        self.row_bytes = int(np.prod(self.shape[1:], dtype=np.int64)) * self.dtype.itemsize
        self._owner = path is None
        self._fd: list[int] = []  # the write descriptor, opened once (closed by `close` or when collected)
        if path is None:
            fd, path = tempfile.mkstemp(prefix="heaparchive-rows-", suffix=".bin", dir=directory)
            os.ftruncate(fd, self.row_bytes * self.shape[0])
            os.close(fd)
        self._finalizer = weakref.finalize(self, _release, self._fd, path if self._owner else None)
        self.path = path

    # a task in another process reopens the same file (and never deletes it)
    def __reduce__(self):
        return (_reopen, (self.shape, self.dtype.str, self.path))

    @property
    def ndim(self) -> int:
        return len(self.shape)

    def write_rows(self, rows: np.ndarray, data: np.ndarray) -> None:
        """data[i] goes to row rows[i] (rows increasing; one write per contiguous run)."""
        rows = np.asarray(rows, dtype=np.int64)
        data = np.ascontiguousarray(data, dtype=self.dtype)
        if rows.size == 0:
            return
        if data.shape != (rows.size, *self.shape[1:]):
            raise ValueError(f"rows: expected data of shape {(rows.size, *self.shape[1:])}, got {data.shape}")
        if rows.min() < 0 or rows.max() >= self.shape[0]:
            raise ValueError(f"rows outside 0..{self.shape[0] - 1}")
        if not self._fd:
            self._fd.append(os.open(self.path, os.O_WRONLY))
        fd = self._fd[0]
        if int(rows[-1]) - int(rows[0]) == rows.size - 1:  # one contiguous run (rows increase)
            runs = [(0, rows.size)]
        else:
            breaks = np.flatnonzero(np.diff(rows) != 1) + 1
            runs = list(zip(np.r_[0, breaks], np.r_[breaks, rows.size]))
        for a, b in runs:
            buf = memoryview(data[a:b]).cast("B")
            off = int(rows[a]) * self.row_bytes
            while buf:
                n = os.pwrite(fd, buf, off)
                buf, off = buf[n:], off + n

    def truncate(self, n_rows: int) -> None:
        """Keep only the first n_rows rows (a pass that stopped early)."""
        n = int(n_rows)
        if not 0 <= n <= self.shape[0]:
            raise ValueError(f"truncate: {n} rows of {self.shape[0]}")
        self.shape = (n, *self.shape[1:])
        if self._owner:
            os.truncate(self.path, self.row_bytes * n)

    def read_block(self, r0: int, r1: int) -> np.ndarray:
        """Rows r0..r1-1 as an array."""
        r0, r1 = max(0, int(r0)), min(self.shape[0], int(r1))
        n = max(0, r1 - r0)
        with open(self.path, "rb") as fh:
            fh.seek(r0 * self.row_bytes)
            a = np.fromfile(fh, dtype=self.dtype, count=n * (self.row_bytes // self.dtype.itemsize))
        return a.reshape((n, *self.shape[1:]))

    def window(self, r0: int, r1: int) -> "RowWindow":
        """Rows r0..r1-1, read only when asked for (`RowWindow`)."""
        return RowWindow(self, r0, r1)

    def __array__(self, dtype=None, copy=None):
        a = self.read_block(0, self.shape[0])
        return a.astype(dtype, copy=False) if dtype is not None else a

    def __len__(self) -> int:
        return self.shape[0]

    def close(self) -> None:
        """Close the write descriptor; remove the file (owner only)."""
        self._finalizer()


class RowWindow:
    """Rows r0..r1-1 of a `RowFile` as a lazy 2-D array: `shape`, slices of rows (another window) and
    `read_block`, so that a consumer reading block by block never holds them all."""

    def __init__(self, rows: RowFile, r0: int, r1: int):
        self.rows = rows
        self.r0 = max(0, int(r0))
        self.r1 = max(self.r0, min(rows.shape[0], int(r1)))
        self.shape = (self.r1 - self.r0, *rows.shape[1:])
        self.dtype = rows.dtype

    def __len__(self) -> int:
        return self.shape[0]

    def __getitem__(self, key):
        if not isinstance(key, slice) or key.step not in (None, 1):
            raise TypeError("RowWindow: only slices of rows")
        a, b, _ = key.indices(self.shape[0])
        return RowWindow(self.rows, self.r0 + a, self.r0 + max(a, b))

    def read_block(self, a: int, b: int) -> np.ndarray:
        a, b = max(0, int(a)), min(self.shape[0], int(b))
        return self.rows.read_block(self.r0 + a, self.r0 + max(a, b))

    def __array__(self, dtype=None, copy=None):
        a = self.read_block(0, self.shape[0])
        return a.astype(dtype, copy=False) if dtype is not None else a


def _reopen(shape, dtype, path) -> RowFile:
    return RowFile(shape[0], shape[1:], dtype, path=path)
