"""The write side of the API: the CLI's guarantees (read-only unless asked, the lock, one commit
per write, nothing written on refusal)."""

from __future__ import annotations

import threading

import pytest

import heaparchive as ha
from helpers import write_meta
from heaparchive.archive import lock
from heaparchive.archive.location import parse_location


def _versions(path) -> list[str]:
    return [v.id for v in ha.open_archive(path).log()]


def test_read_only_unless_asked(tmp_path, tiny_run):
    video, meta, rig = tiny_run
    w = ha.open_archive(tmp_path / "arch", mode="w")
    assert not (tmp_path / "arch").exists()  # opening for writing creates nothing
    assert w.ingest(video, meta, rig).status == "ingested"
    before = _versions(tmp_path / "arch")
    r = ha.open_archive(tmp_path / "arch")
    for call in (lambda: r.ingest(video, meta, rig), lambda: r.process(), lambda: r.tag("x"),
                 lambda: r.gc(dry_run=True), lambda: r.amend("x", meta=meta)):
        with pytest.raises(ha.ReadOnlyError, match="open read-only .*mode='w'"):
            call()
    assert _versions(tmp_path / "arch") == before


def test_ingest_is_one_commit_and_reads_the_new_tip(tmp_path, tiny_run):
    video, meta, rig = tiny_run
    arch = ha.open_archive(tmp_path / "arch", mode="w")
    res = arch.ingest(video, meta, rig)
    n = len(_versions(tmp_path / "arch"))
    assert list(arch.runs().index) == [res.run_id]
    assert arch.ingest(video, meta, rig).status == "exists"  # nothing written again
    assert len(_versions(tmp_path / "arch")) == n
    old = arch.snapshot
    sid = arch.tag("first")
    assert sid == old and arch.tags() == {"first": sid}
    with pytest.raises(ha.ArchiveError, match="already exists"):
        arch.tag("first")
    with pytest.raises(ha.InputError, match="not a valid name"):
        ha.open_archive(tmp_path / "elsewhere", mode="w").tag("-bad name")
    assert not (tmp_path / "elsewhere").exists()


def test_a_refused_ingest_leaves_the_archive_unchanged(tmp_path, tiny_run):
    video, meta, rig = tiny_run
    arch = ha.open_archive(tmp_path / "arch", mode="w")
    arch.ingest(video, meta, rig)
    before = _versions(tmp_path / "arch")
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    with pytest.raises(ha.InputError):
        arch.ingest(video, bad, rig)
    with pytest.raises(ha.NotFoundError):
        arch.process(["no-such-run"])
    assert _versions(tmp_path / "arch") == before


def test_a_write_waits_for_the_lock(tmp_path, tiny_run, monkeypatch):
    """Another writer holding the archive's lock: the write times out, refused whole."""
    video, meta, rig = tiny_run
    arch = ha.open_archive(tmp_path / "arch", mode="w")
    run_id = arch.ingest(video, meta, rig).run_id
    before = _versions(tmp_path / "arch")
    held, release = threading.Event(), threading.Event()

    def other_writer():
        with lock.exclusive(parse_location(tmp_path / "arch").lock_path, 10):
            held.set()
            release.wait(30)

    t = threading.Thread(target=other_writer)
    t.start()
    try:
        assert held.wait(10)
        monkeypatch.setenv("HEAPARCHIVE_LOCK_TIMEOUT", "0.3")
        with pytest.raises(ha.ArchiveError, match="timed out .* waiting for the lock"):
            arch.amend(run_id, meta=write_meta(tmp_path / "amended.json", operator="someone else"))
    finally:
        release.set()
        t.join()
    assert _versions(tmp_path / "arch") == before


def test_folder_ingest_reprocess_and_gc_dry_runs(tmp_path, tiny_run):
    """ingest_folder finds the run by stem; reprocess and gc with dry_run plan and change nothing."""
    video, meta, rig = tiny_run
    arch = ha.open_archive(tmp_path / "arch", mode="w")
    res = arch.ingest_folder(video.parent)
    assert res["counts"]["ingested"] == 1 and not res["failed"]
    [run_id] = list(arch.runs().index)
    before = _versions(tmp_path / "arch")
    plan = arch.reprocess(dry_run=True)
    assert plan.dry_run and [p.run_id for p in plan.todo] == [run_id]
    swept = arch.gc(0, dry_run=True)
    assert "expire_candidates" in swept
    with pytest.raises(ha.InputError, match="older_than_days"):
        arch.gc(-1, dry_run=True)
    assert _versions(tmp_path / "arch") == before
