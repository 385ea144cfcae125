"""Space-time products spilled to files while the tasks run (memory flat in the frame count)."""

from __future__ import annotations

import gc
import pickle
from pathlib import Path

import numpy as np

from heaparchive.archive.repo import Archive  # noqa: E402
from heaparchive.operations.ingest import ingest  # noqa: E402
from heaparchive.pipeline.process import compute_run, plan_run, process  # noqa: E402
from heaparchive.pipeline.spec import load_spec  # noqa: E402
from heaparchive.pipeline.spill import RowFile  # noqa: E402
from heap_scenes import make_scene, products  # noqa: E402


def test_rowfile_rows_in_any_runs_read_back_and_cleanup(tmp_path):
    rf = RowFile(10, (3,), np.float32, directory=str(tmp_path))
    assert rf.shape == (10, 3) and rf.ndim == 2 and len(rf) == 10
    data = np.arange(15, dtype=np.float32).reshape(5, 3)
    rf.write_rows(np.array([0, 1, 2, 7, 9]), data)  # three contiguous runs
    full = np.asarray(rf)
    np.testing.assert_array_equal(full[[0, 1, 2, 7, 9]], data)
    assert not full[[3, 4, 5, 6, 8]].any()  # untouched rows read as zeros
    np.testing.assert_array_equal(rf.read_block(7, 100), full[7:])
    # a task in another process gets the same file and never deletes it
    copy = pickle.loads(pickle.dumps(rf))
    copy.write_rows(np.array([3]), np.full((1, 3), 5, np.float32))
    assert np.asarray(rf)[3].tolist() == [5, 5, 5]
    copy.close()
    assert Path(rf.path).exists()
    rf.close()
    assert not Path(rf.path).exists()


def test_rowfile_refuses_rows_outside_or_the_wrong_shape(tmp_path):
    rf = RowFile(4, (2,), np.uint8, directory=str(tmp_path))
    for rows, data in ((np.array([4]), np.zeros((1, 2))), (np.array([0, 1]), np.zeros((1, 2)))):
        try:
            rf.write_rows(rows, data)
        except ValueError:
            continue
        raise AssertionError("expected a ValueError")


def test_spilled_products_equal_the_in_memory_ones_and_leave_nothing_behind(tmp_path):
    s = make_scene(tmp_path / "scene", 5)
    arch = tmp_path / "arch"
    rid = ingest(arch, s.video, s.meta, s.rig_log).run_id
    spec = load_spec("standard")
    A = Archive.open(arch)
    mem = compute_run(A, rid, spec, plan_run(A.read().root, rid, spec))[0]  # no spill_dir: arrays in memory
    assert isinstance(mem["surface"], np.ndarray)
    spill = tmp_path / "spill"
    spill.mkdir()
    disk = compute_run(A, rid, spec, plan_run(A.read().root, rid, spec), spill_dir=spill)[0]
    assert isinstance(disk["surface"], RowFile) and isinstance(disk["wall_line"], RowFile)
    for k in ("surface", "wall_line"):
        a, b = np.asarray(mem[k]), np.asarray(disk[k])
        assert a.dtype == b.dtype and a.shape == b.shape
        np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(mem["t_video_s"], disk["t_video_s"])
    del disk
    gc.collect()
    assert not any(spill.iterdir())  # the files go with their owner
    # process(): products through the files into the archive, the scratch folder removed after the commit
    assert process(arch, [rid], spec)[0].status == "processed"
    stored = products(arch, rid)
    np.testing.assert_array_equal(stored["measure/surface"], np.asarray(mem["surface"]))
    np.testing.assert_array_equal(stored["measure/wall_line"], np.asarray(mem["wall_line"]))
    cache = Archive.open(arch).location.cache_dir
    assert not [p for p in cache.iterdir() if p.name.startswith(".tmp")]


def test_a_row_window_reads_only_its_rows(tmp_path):
    import numpy as np

    from heaparchive.pipeline.spill import RowFile

    rf = RowFile(20, (3,), np.float32, directory=str(tmp_path))
    data = np.arange(60, dtype=np.float32).reshape(20, 3)
    rf.write_rows(np.arange(20), data)
    w = rf.window(4, 15)
    assert w.shape == (11, 3) and len(w) == 11
    np.testing.assert_array_equal(w.read_block(2, 5), data[6:9])
    np.testing.assert_array_equal(np.asarray(w[3:7]), data[7:11])
    np.testing.assert_array_equal(w[3:][:2].read_block(0, 10), data[7:9])
    rf.close()
