"""The catalog table (archive/catalog.py): kept by every commit, equal to what the run groups say,
rebuilt for archives made before it, and what planning reads."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from helpers import write_meta, write_video

from heaparchive.archive import catalog, layout
from heaparchive.archive.repo import Archive
from heaparchive.operations.ingest import ingest
from heaparchive.pipeline.process import plan, plan_run
from heaparchive.pipeline.spec import load_spec
from heaparchive.archive.query import catalog as catalog_rows


def _run(tmp_path, i: int, **meta):
    video = write_video(tmp_path / f"v{i}.avi", n=8, seed=i)
    return video, write_meta(tmp_path / f"v{i}.json", run_id=f"run-{i}", **meta)


def _ingest(arch_path, tmp_path, i: int, **meta) -> str:
    return ingest(arch_path, *_run(tmp_path, i, **meta)).run_id


def _fake_products(arch: Archive, run_id: str, *, mode: str = "fixed") -> None:
    """Products written by a plain transaction body (not the pipeline): the table follows anyway."""
    with arch.transaction(f"products {run_id}", command="test") as root:
        g = layout.run_group(root, run_id)
        layout.write_products(g, measure=None, series={"t": (("t",), np.arange(3.0), "s", "t")},
                              summary={"run_id": run_id, "mode": mode, "F_in_cm2_s": 1.25, "X_c_cm": 7.0,
                                       "regime": "intermittent", "quality": {"status": "ok", "flags": []}},
                              provenance={"pipeline": "standard",
                                          "steps": {"measure": {"key": "m"}, "analysis": {"key": "a"}}}, coords={})


def _three_runs_one_processed(tmp_path, processed: int):
    a = tmp_path / "arch"
    ids = [_ingest(a, tmp_path, i) for i in range(3)]
    arch = Archive.open(a)
    _fake_products(arch, ids[processed])
    return arch, ids


def test_table_matches_the_run_groups_after_ingest_and_products(tmp_path):
    arch, ids = _three_runs_one_processed(tmp_path, 1)
    root = arch.read().root
    stored = catalog.read(root)
    assert stored is not None and sorted(stored) == ids
    assert stored == catalog.scan(root)
    row = catalog.public(stored[ids[1]])
    assert row["processed"] is True and row["F_in_cm2_s"] == 1.25 and row["quality"] == "ok"
    assert stored[ids[0]]["processed"] is False and stored[ids[0]]["cell_length_cm"] == 28.0
    assert set(row) == set(catalog.COLUMNS) - {"current"}


def test_archive_without_table_is_scanned_then_rebuilt_by_the_next_commit(tmp_path):
    a = tmp_path / "arch"
    ids = [_ingest(a, tmp_path, i) for i in range(2)]
    arch = Archive.open(a)
    with arch.transaction("drop the table (an archive made before it)", command="test") as root:
        del root[catalog.GROUP]
    root = arch.read().root
    assert catalog.read(root) is None
    assert [r["run_id"] for r in catalog_rows(root)] == ids  # scanned from the groups
    ids.append(_ingest(a, tmp_path, 2))
    root = arch.read().root
    assert catalog.read(root) == catalog.scan(root) and len(catalog.read(root)) == 3


def test_table_of_another_format_is_not_trusted(tmp_path):
    a = tmp_path / "arch"
    rid = _ingest(a, tmp_path, 0)
    arch = Archive.open(a)
    with arch.transaction("an older entry format", command="test") as root:
        root[catalog.GROUP].attrs["format"] = {"version": 0, "columns": ["run_id"]}
    root = arch.read().root
    assert catalog.read(root) is None
    assert catalog_rows(root)[0]["run_id"] == rid and catalog_rows(root)[0]["mode"] == "fixed"


def test_run_missing_from_the_table_is_read_from_its_group(tmp_path):
    a = tmp_path / "arch"
    ids = [_ingest(a, tmp_path, i) for i in range(2)]
    arch = Archive.open(a)
    b = catalog.bucket(ids[0])
    with arch.transaction("lose an entry", command="test") as root:  # changes no run: the table is not refreshed
        arr = root[f"{catalog.GROUP}/entries"]
        entries = json.loads(str(np.asarray(arr[b])))
        del entries[ids[0]]
        arr[b] = json.dumps(entries)
    root = arch.read().root
    assert ids[0] not in catalog.read(root)
    assert [r["run_id"] for r in catalog_rows(root)] == ids


def test_failed_body_leaves_table_and_archive_as_they_were(tmp_path):
    a = tmp_path / "arch"
    rid = _ingest(a, tmp_path, 0)
    arch = Archive.open(a)
    head = arch.head()
    with pytest.raises(RuntimeError):
        with arch.transaction("half", command="test") as root:
            layout.run_group(root, rid).attrs["metadata"] = {"feed": {"mode": "variable", "h0_cm": 3}}
            raise RuntimeError("killed half-way")
    assert arch.head() == head
    assert catalog.read(arch.read().root)[rid]["mode"] == "fixed"


def test_plan_from_the_table_equals_plan_from_the_groups(tmp_path):
    arch, ids = _three_runs_one_processed(tmp_path, 0)
    root = arch.read().root
    for spec in (load_spec("standard"), load_spec("quick")):
        for force in (False, True):
            assert plan(arch, None, spec, force=force) == [plan_run(root, rid, spec, force=force) for rid in ids]


def test_concurrent_ingests_all_reach_the_table(tmp_path):
    a = tmp_path / "arch"
    _ingest(a, tmp_path, 0)  # the archive exists before the race
    runs = [_run(tmp_path, i) for i in range(1, 5)]
    procs = [subprocess.Popen([sys.executable, "-m", "heaparchive", "ingest", str(v), "--meta", str(m),
                               "--archive", str(a)], stdout=subprocess.PIPE, stderr=subprocess.PIPE)
             for v, m in runs]
    for p in procs:
        out, err = p.communicate(timeout=120)
        assert p.returncode == 0, err
    root = Archive.open(a).read().root
    stored = catalog.read(root)
    assert sorted(stored) == [f"run-{i}" for i in range(5)]
    assert stored == catalog.scan(root)
