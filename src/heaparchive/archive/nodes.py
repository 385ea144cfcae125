"""Writing a tree of groups and arrays at once.

zarr's `create_array`, called once per array, deletes the path, checks that no
parent is an array and rewrites every parent group's metadata: milliseconds of
Python an array on an icechunk session, even when many run concurrently, and a
run's products are some 30 arrays (docs/benchmarks.md, "Issue 17, fourth
round"). Here the whole tree's metadata goes to zarr's `create_hierarchy` in
one call, which reads each parent once, and the arrays' chunks are then
encoded in-line with zarr's own codecs and stored concurrently on zarr's event
loop (`_encoder`: zarr's `setitem` of each costs more than the store's writes).

An `ArrayJob` carries the metadata zarr's own `create_array` writes for the
same keywords (zarr's default serializer and compressor; compared in
tests/archive/test_nodes.py, so that a zarr release with other defaults is
caught rather than silently written side by side).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import numpy as np
import zarr

__all__ = ["ArrayJob", "array_job", "write_tree"]


@dataclass(frozen=True)
class ArrayJob:
    """An array to write: its name (a path under the tree's parent), its data (an ndarray or a
    spilled row file with `read_block`), and its zarr v3 metadata."""

    name: str
    data: Any
    metadata: Any


@lru_cache(maxsize=None)
def _zarr_dtype(dtype: np.dtype):
    """zarr's data type for a numpy one (a registry lookup, some 30 a commit; the types are immutable)."""
    from zarr.core.dtype import parse_dtype

    return parse_dtype(dtype, zarr_format=3)


def _metadata(shape: tuple[int, ...], dtype: np.dtype, chunks: tuple[int, ...], dims: tuple[str, ...],
              attributes: dict | None, compress: bool):
    from zarr.core.array import default_compressors_v3, default_serializer_v3
    from zarr.core.metadata import ArrayV3Metadata

    zdtype = _zarr_dtype(dtype)
    codecs = (default_serializer_v3(zdtype), *(default_compressors_v3(zdtype) if compress else ()))
    return ArrayV3Metadata(shape=shape, data_type=zdtype,
                           chunk_grid={"name": "regular", "configuration": {"chunk_shape": chunks}},
                           chunk_key_encoding={"name": "default", "configuration": {"separator": "/"}},
                           fill_value=zdtype.default_scalar(), codecs=codecs, attributes=attributes or {},
                           dimension_names=list(dims))


def array_job(name: str, data, dims: tuple[str, ...], *, units: str | None = None, long_name: str | None = None,
              chunks: tuple[int, ...] | None = None, compress: bool = True, **attrs) -> ArrayJob:
    """The array `name` holding `data` along `dims`, with `units`, `long_name` and any other
    attributes (None values left out); one chunk unless `chunks`; zstd-compressed unless not `compress`."""
    if not hasattr(data, "read_block"):
        data = np.asarray(data)
    meta = {k: v for k, v in {"units": units, "long_name": long_name, **attrs}.items() if v is not None}
    shape = tuple(int(n) for n in data.shape)
    return ArrayJob(name, data, _metadata(shape, np.dtype(data.dtype), tuple(chunks or shape or (1,)), dims,
                                          meta or None, compress))


def _encoder(arr):
    """The array's chunk encoder, chunk (ndarray) -> bytes, or None where zarr would skip the chunk
    (all fill value: zarr's `write_empty_chunks` off): zarr's own codecs, called in-line. zarr's
    `setitem` runs the same codecs, but through its batching, and its compressor in a worker
    thread, a fixed cost a call that a commit's some 30 small chunks paid one by one. None (the
    caller uses `setitem`) where the array's pipeline is not zarr's plain array -> bytes -> bytes."""
    from zarr.core.buffer import default_buffer_prototype
    from zarr.core.codec_pipeline import BatchedCodecPipeline

    pipe = arr.codec_pipeline
    if not isinstance(pipe, BatchedCodecPipeline) or pipe.array_array_codecs:
        return None
    codecs = (pipe.array_bytes_codec, *pipe.bytes_bytes_codecs)
    if not all(hasattr(c, "_encode_sync") for c in codecs):
        return None
    spec = arr.metadata.get_chunk_spec((0,) * arr.ndim, arr.config, default_buffer_prototype())

    def encode(chunk: np.ndarray):
        buf = spec.prototype.nd_buffer.from_numpy_array(chunk)
        if not spec.config.write_empty_chunks and buf.all_equal(spec.fill_value):
            return None
        for codec in codecs:
            buf = codec._encode_sync(buf, spec)
        return buf
    return encode


def _chunks_of(block: np.ndarray, chunks: tuple[int, ...], fill, row0: int):
    """(chunk coordinates, chunk) of a block of rows starting at `row0` (a multiple of the chunks'
    rows); a chunk cut by the array's end padded with the fill value, as zarr pads it."""
    from itertools import product

    rest = [range(-(-n // c)) for n, c in zip(block.shape[1:], chunks[1:])]
    for i0 in range(0, block.shape[0], chunks[0]):
        for ks in product(*rest):
            part = block[(slice(i0, i0 + chunks[0]), *(slice(k * c, (k + 1) * c) for k, c in zip(ks, chunks[1:])))]
            if part.shape != chunks:
                full = np.full(chunks, fill, dtype=block.dtype)
                full[tuple(slice(0, n) for n in part.shape)] = part
                part = full
            yield ((row0 + i0) // chunks[0], *ks), part


#: A chunk of at least this many bytes is compressed in a worker thread (zstd lets go of the GIL, so
#: a space-time product's chunks are compressed on both cores); a smaller one costs less in-line
#: than the hand-over to a thread.
THREAD_BYTES = 1 << 16


async def _write_block(arr, encode, block: np.ndarray, row0: int) -> None:
    import asyncio

    async def put(coords, part: np.ndarray) -> None:
        buf = encode(part) if part.nbytes < THREAD_BYTES else await asyncio.to_thread(encode, part)
        if buf is not None:  # a chunk zarr leaves out: nothing to delete, the array was just created empty
            await (arr.store_path / arr.metadata.encode_chunk_key(coords)).set(buf)
    await asyncio.gather(*(put(coords, part)
                           for coords, part in _chunks_of(block, arr.chunks, arr.metadata.fill_value, row0)))


async def _fill(arr, data) -> None:
    """Write `data` (an ndarray, or a spilled row file read a few thousand rows at a time) into the
    array `arr` just created (no chunk stored yet), its chunks' bytes as zarr's `setitem` would
    write them."""
    encode = _encoder(arr) if arr.ndim else None
    if hasattr(data, "read_block"):
        step = arr.chunks[0] * max(1, 4096 // max(1, arr.chunks[0]))
        for r0 in range(0, data.shape[0], step):
            block = data.read_block(r0, r0 + step)
            await (arr.setitem(slice(r0, r0 + step), block) if encode is None else _write_block(arr, encode, block, r0))
    elif data.size:
        await (arr.setitem(Ellipsis, data) if encode is None else _write_block(arr, encode, data, 0))


def write_tree(parent: zarr.Group, groups: dict[str, dict], arrays: list[ArrayJob]) -> None:
    """Create the groups (path under `parent` -> attributes) and arrays, replacing whatever is
    stored at each path given (a group given is emptied, as `create_group(overwrite=True)` does;
    paths not given are left as they are), then fill the arrays."""
    import asyncio

    from zarr.core.group import GroupMetadata
    from zarr.core.sync import sync

    nodes: dict[str, Any] = {path: GroupMetadata(attributes=attrs or {}) for path, attrs in groups.items()}
    nodes.update({job.name: job.metadata for job in arrays})
    if not nodes:
        return

    async def every() -> None:
        # zarr's Group keeps its AsyncGroup as `_async_group`: opening it anew (zarr.api.asynchronous)
        # would read the group's metadata once more
        made = {path: node async for path, node in parent._async_group.create_hierarchy(nodes, overwrite=True)}
        await asyncio.gather(*(_fill(made[job.name], job.data) for job in arrays))

    sync(every())
