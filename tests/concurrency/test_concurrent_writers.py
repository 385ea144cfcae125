"""Several CLI writers on one local archive at once: nothing lost, nothing duplicated, nothing corrupted.

Each writer is a separate `python -m heaparchive` process. Every commit a
writer reports (its `--json` snapshot ids) must be in the history of main
afterwards — the failure mode of unlocked icechunk local storage is exactly a
commit that reported success and then vanished.
"""

from __future__ import annotations

import json
import os
import subprocess
import time

import pytest

from heaparchive.archive import layout
from heaparchive.archive.repo import Archive
from heap_scenes import CLI, check_run_complete

TINY = dict(width_px=240, height_px=180, fps=10, duration_s=12)  # 120 frames: the work here is the commits


def _start(*args) -> subprocess.Popen:
    return subprocess.Popen([*CLI, *map(str, args), "--json"], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, env={**os.environ, "HEAPARCHIVE_LOCK_TIMEOUT": "120"})


def _finish(procs: list[subprocess.Popen], timeout: float = 180) -> list[dict]:
    outs = []
    deadline = time.monotonic() + timeout
    for p in procs:
        out, err = p.communicate(timeout=max(1.0, deadline - time.monotonic()))
        assert p.returncode == 0, f"{p.args} exited {p.returncode}:\n{out}\n{err}"
        outs.append(json.loads(out))
    return outs


def _reported_snapshots(out: dict) -> set[str]:
    if "runs" in out:
        return {r["snapshot"] for r in out["runs"] if r.get("snapshot")}
    return {out["snapshot"]} if out.get("snapshot") else set()


@pytest.mark.slow
def test_concurrent_ingest_process_reprocess(tmp_path, scenes):
    ss = [scenes.get(20 + i, **TINY) for i in range(6)]
    arch = tmp_path / "arch"  # does not exist yet: the writers race to create it too

    # phase 1: five ingests at once (one of them a second copy of the first video)
    procs = [_start("ingest", s.video, "--meta", s.meta, "--rig-log", s.rig_log, "--archive", arch) for s in ss[:4]]
    procs.append(_start("ingest", ss[0].video, "--meta", ss[0].meta, "--archive", arch))
    outs = _finish(procs)
    reported = set().union(*map(_reported_snapshots, outs))
    assert {o["run_id"] for o in outs} == {s.run_id for s in ss[:4]}
    assert sorted(o["status"] for o in outs if o["run_id"] == ss[0].run_id) == ["exists", "ingested"]

    a = Archive.open(arch)
    hist = a.history()
    assert reported <= {v.id for v in hist}, "a commit reported by a writer is missing"
    assert [v.message for v in hist[-2:]] == ["Create heaparchive archive", "Repository initialized"]
    assert sorted(v.metadata["run_id"] for v in hist if v.metadata.get("command") == "ingest") == \
        sorted(s.run_id for s in ss[:4])
    root = a.read().root
    assert layout.run_ids(root) == sorted(s.run_id for s in ss[:4])
    assert len(layout.sha_index(root)) == 4
    for s in ss[:4]:
        check_run_complete(root, s.run_id, s.video.read_bytes())

    # phase 2: process, process, reprocess, process with another pipeline and a batch ingest, all at once
    batch = tmp_path / "batch"
    scenes.folder(batch, [24, 25], **TINY)
    r = [s.run_id for s in ss]
    procs = [
        _start("process", r[0], "--pipeline", "quick", "--archive", arch),
        _start("process", r[1], "--pipeline", "quick", "--archive", arch),
        _start("reprocess", "--pipeline", "quick", "--archive", arch),
        _start("process", r[2], "--pipeline", "standard", "--archive", arch),
        _start("ingest", batch, "--archive", arch),
    ]
    outs = _finish(procs)
    reported |= set().union(*map(_reported_snapshots, outs))
    a = Archive.open(arch)
    hist = a.history()
    assert reported <= {v.id for v in hist}, "a commit reported by a writer is missing"
    root = a.read().root
    assert layout.run_ids(root) == sorted(r)
    for s in ss:
        check_run_complete(root, s.run_id, s.video.read_bytes())
    # every process commit that any writer reported is one product write; no run got the same products twice
    writes = [(v.metadata["run_id"], v.metadata["pipeline_sha256"]) for v in hist if v.metadata.get("command") == "process"]
    consecutive_dupes = [w for i, w in enumerate(writes[:-1]) if w == writes[i + 1]]
    assert not consecutive_dupes, writes
    for rid in r[:4]:
        p = root[f"runs/{rid}/products"].attrs["provenance"]
        has_surface = "surface" in root[f"runs/{rid}/products/measure"]
        assert has_surface == (p["pipeline"] == "standard"), (rid, p["pipeline"])  # products match provenance

    # the scheduled job then brings everything up to date, and a second run has nothing to do
    out = json.loads(subprocess.run([*CLI, "reprocess", "--pipeline", "quick", "--json", "--archive", str(arch)],
                                    capture_output=True, text=True, check=True).stdout)
    assert out["failed"] == []
    head = Archive.open(arch).head()
    again = subprocess.run([*CLI, "reprocess", "--pipeline", "quick", "--archive", str(arch)],
                           capture_output=True, text=True, check=True)
    assert "no commit made" in again.stdout and Archive.open(arch).head() == head
    root = Archive.open(arch).read().root
    assert all(root[f"runs/{rid}/products"].attrs["provenance"]["pipeline"] == "quick" for rid in r)
