"""archive.nodes: a tree of groups and arrays written in one go, as zarr's own calls would write it."""

from __future__ import annotations

import numpy as np
import pytest
import zarr
from zarr.storage import MemoryStore

from heaparchive.archive.nodes import array_job, write_tree

CASES = [
    ("f4_2d", np.arange(12, dtype=np.float32).reshape(4, 3), ("frame", "x"), dict(chunks=(2, 3), units="cm")),
    ("f8", np.linspace(0, 1, 7), ("frame",), dict(units="s", long_name="time")),
    ("u1_2d", np.arange(6, dtype=np.uint8).reshape(2, 3), ("frame", "y"), dict(chunks=(1, 3))),
    ("i8", np.array([3, -1, 2], dtype=np.int64), ("frame",), dict(long_name="pts")),
    ("i1", np.array([-1, 0, 1], dtype=np.int8), ("event",), dict(flag_values=[-1, 0, 1], flag_meanings="a b c")),
    ("i2", np.array([0, 1], dtype=np.int16), ("row",), dict(flag_meanings=["x", "y"])),
    ("bool", np.array([True, False, True]), ("frame",), {}),
    ("empty", np.zeros(0), ("event",), dict(units="cm")),
    ("raw", np.arange(5, dtype=np.uint8), ("byte",), dict(compress=False)),
]


def _zarr_create_array(name, data, dims, kw):
    """What zarr's own create_array writes for the same keywords (layout's writer before archive.nodes)."""
    kw = dict(kw)
    compress = kw.pop("compress", True)
    chunks = kw.pop("chunks", None) or data.shape or (1,)
    g = zarr.open_group(MemoryStore(), mode="w")
    extra = {} if compress else {"compressors": None}
    return g.create_array(name, shape=data.shape, dtype=data.dtype, chunks=chunks, dimension_names=list(dims),
                          attributes=kw or None, **extra)


@pytest.mark.parametrize("name,data,dims,kw", CASES, ids=[c[0] for c in CASES])
def test_metadata_is_what_zarr_create_array_writes(name, data, dims, kw):
    job = array_job(name, data, dims, **kw)
    assert job.metadata.to_dict() == _zarr_create_array(name, data, dims, kw).metadata.to_dict()


def test_a_tree_is_written_whole_and_reads_back():
    root = zarr.open_group(MemoryStore(), mode="w")
    p = root.create_group("runs").create_group("r1").create_group("products")
    write_tree(p, {"measure": {"calibration": {"px_per_cm": 20.5}}, "series": {}},
               [array_job(f"measure/{n}", d, dims, **kw) for n, d, dims, kw in CASES]
               + [array_job("series/t", np.arange(3.0), ("t",), units="s")])
    m = p["measure"]
    assert dict(m.attrs) == {"calibration": {"px_per_cm": 20.5}}
    for n, d, dims, kw in CASES:
        np.testing.assert_array_equal(m[n][...], d)
        assert m[n].metadata.dimension_names == dims
        assert m[n].chunks == tuple(kw.get("chunks") or d.shape or (1,))
    assert m["f8"].attrs["units"] == "s" and m["f8"].attrs["long_name"] == "time"
    np.testing.assert_array_equal(p["series/t"][...], [0.0, 1.0, 2.0])
    assert sorted(root["runs/r1"].group_keys()) == ["products"]


def test_a_group_given_is_replaced_and_one_not_given_is_kept():
    root = zarr.open_group(MemoryStore(), mode="w")
    p = root.create_group("products")
    write_tree(p, {"measure": {"v": 1}, "series": {}},
               [array_job("measure/old", np.arange(3), ("frame",)), array_job("series/t", np.arange(2.0), ("t",))])
    write_tree(p, {"measure": {}}, [array_job("measure/new", np.ones(2), ("frame",))])
    assert sorted(p["measure"].array_keys()) == ["new"]
    assert dict(p["measure"].attrs) == {}
    np.testing.assert_array_equal(p["series/t"][...], [0.0, 1.0])


def test_a_spilled_row_file_is_written_block_by_block():
    class Rows:
        shape, dtype = (10000, 3), np.dtype(np.float32)
        reads: list[tuple[int, int]] = []

        def read_block(self, r0, r1):
            self.reads.append((r0, r1))
            return np.arange(r0 * 3, min(r1, 10000) * 3, dtype=np.float32).reshape(-1, 3)

    root = zarr.open_group(MemoryStore(), mode="w")
    rows = Rows()
    write_tree(root, {}, [array_job("surface", rows, ("frame", "x"), chunks=(256, 3))])
    np.testing.assert_array_equal(root["surface"][...], np.arange(30000, dtype=np.float32).reshape(-1, 3))
    assert len(rows.reads) > 1


def test_nothing_to_write_touches_nothing():
    root = zarr.open_group(MemoryStore(), mode="w")
    write_tree(root, {}, [])
    assert list(root.keys()) == []


def _stored(store: MemoryStore) -> dict[str, bytes]:
    return {k: bytes(v.to_bytes()) for k, v in store._store_dict.items()}


BYTE_CASES = CASES + [
    ("zeros", np.zeros(5), ("frame",), {}),  # all fill value: zarr writes no chunk
    ("nan_f4", np.array([np.nan, 1.0, -0.0], dtype=np.float32), ("frame",), {}),
    ("neg_zero", np.array([-0.0, -0.0]), ("frame",), {}),  # not the fill value 0.0 bit for bit
    ("edges_2d", np.arange(7 * 5, dtype=np.float64).reshape(7, 5), ("frame", "x"), dict(chunks=(3, 2))),
    ("part_zero_2d", np.pad(np.ones((2, 2)), ((0, 3), (0, 2))), ("frame", "x"), dict(chunks=(2, 2))),
]


@pytest.mark.parametrize("name,data,dims,kw", BYTE_CASES, ids=[c[0] for c in BYTE_CASES])
def test_chunks_are_the_bytes_zarr_setitem_writes(name, data, dims, kw):
    """The in-line encoder against zarr's own write of the same data, key by key and byte by byte
    (padded edge chunks, chunks left out as all fill value, -0.0 against the fill value 0.0)."""
    ours = MemoryStore()
    write_tree(zarr.open_group(ours, mode="w"), {}, [array_job(name, data, dims, **kw)])
    arr = _zarr_create_array(name, data, dims, kw)
    if data.size:
        arr[...] = data
    theirs = arr.store_path.store
    assert _stored(ours).keys() - {"zarr.json"} == _stored(theirs).keys() - {"zarr.json"}
    for key, value in _stored(theirs).items():
        if key != "zarr.json":
            assert _stored(ours)[key] == value, key


@pytest.mark.parametrize("width,chunks", [(7, (300, 4)), (64, (300, 64))], ids=["small-chunks", "thread-chunks"])
def test_a_row_file_is_stored_as_zarr_setitem_stores_it(width, chunks):
    """Chunks compressed in-line and (at least `THREAD_BYTES`) in worker threads, edge chunks padded."""
    from heaparchive.archive.nodes import THREAD_BYTES

    class Rows:
        shape, dtype = (5000, width), np.dtype(np.float32)

        def read_block(self, r0, r1):
            return np.sin(np.arange(r0 * width, min(r1, 5000) * width, dtype=np.float32)).reshape(-1, width)

    assert (np.prod(chunks) * 4 >= THREAD_BYTES) == (width == 64)
    ours = MemoryStore()
    write_tree(zarr.open_group(ours, mode="w"), {}, [array_job("s", Rows(), ("frame", "x"), chunks=chunks)])
    arr = _zarr_create_array("s", np.zeros((5000, width), np.float32), ("frame", "x"), dict(chunks=chunks))
    arr[...] = Rows().read_block(0, 5000)
    theirs = _stored(arr.store_path.store)
    assert _stored(ours).keys() == theirs.keys() and len(theirs) > 16
    assert all(_stored(ours)[k] == v for k, v in theirs.items())
