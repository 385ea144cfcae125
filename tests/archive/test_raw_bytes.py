"""Raw inputs stored bit-exact however the bytes arrive (`layout.write_bytes`), in whole chunks."""

from __future__ import annotations

import numpy as np
import pytest
import zarr

from heaparchive.archive import layout


@pytest.mark.parametrize("sizes", [[5] * 700, [1, 63, 3, 71, 200, 64], [0, 0, 11], []])
def test_pieces_of_any_size_come_back_bit_exact(sizes, monkeypatch):
    monkeypatch.setattr(layout, "RAW_CHUNK", 64)  # small chunks: many chunk boundaries (sizes are around 64)
    rng = np.random.default_rng(len(sizes))
    pieces = [rng.integers(0, 256, n, dtype=np.uint8).tobytes() for n in sizes]
    data = b"".join(pieces)
    g = zarr.group(store=zarr.storage.MemoryStore())
    writes = []
    arr_cls = type(g.create_array("probe", shape=(1,), dtype="uint8"))
    orig = arr_cls.__setitem__

    def spy(self, key, value):
        writes.append(key)
        return orig(self, key, value)

    monkeypatch.setattr(arr_cls, "__setitem__", spy)
    layout.write_bytes(g, "raw", pieces, len(data), sha256="x")
    assert b"".join(layout.read_bytes(g["raw"])) == data
    assert g["raw"].attrs["sha256"] == "x"
    # every write but the last covers whole chunks, starting on a chunk boundary
    chunk = g["raw"].chunks[0]
    for key in writes[:-1]:
        assert key.start % chunk == 0 and (key.stop - key.start) % chunk == 0


def test_a_stream_of_the_wrong_length_is_refused():
    g = zarr.group(store=zarr.storage.MemoryStore())
    with pytest.raises(OSError, match="expected 10"):
        layout.write_bytes(g, "short", [b"abc"], 10)
    with pytest.raises(OSError, match="more than the 2 bytes"):
        layout.write_bytes(g, "long", [b"abc"], 2)
