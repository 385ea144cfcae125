"""Versions: commits with metadata, immutable tags, reading at a ref, aborted writes."""

from __future__ import annotations

import json

import pytest
from typer.testing import CliRunner

from heaparchive._cli.app import app
from heaparchive.archive import layout
from heaparchive.archive.repo import Archive
from heaparchive.errors import ArchiveError, NotFoundError
from heaparchive.operations.ingest import ingest
from helpers import write_meta, write_video

runner = CliRunner()


@pytest.fixture
def two_versions(tmp_path, tiny_run):
    video, meta, rig = tiny_run
    arch = tmp_path / "arch"
    r1 = ingest(arch, video, meta, rig)
    v2 = write_video(tmp_path / "second.avi", seed=5)
    m2 = write_meta(tmp_path / "second.json", run_id="second-run", feed={"mode": "variable", "h0_cm": 20.0})
    r2 = ingest(arch, v2, m2)
    return arch, r1, r2


def test_each_ingest_is_one_commit_with_metadata(two_versions):
    arch, r1, r2 = two_versions
    hist = Archive.open(arch).history()
    assert [h.id for h in hist[:2]] == [r2.snapshot, r1.snapshot]
    assert hist[0].metadata["command"] == "ingest" and hist[0].metadata["run_id"] == "second-run"
    assert {"user", "code_version"} <= set(hist[0].metadata)


def test_log_json_newest_first(two_versions):
    arch, r1, r2 = two_versions
    res = runner.invoke(app, ["log", "--json", "--archive", str(arch)])
    assert res.exit_code == 0
    log = json.loads(res.stdout)
    assert log[0]["id"] == r2.snapshot and log[1]["id"] == r1.snapshot
    assert {"id", "message", "time", "metadata"} <= set(log[0])
    assert log[0]["time"] > log[1]["time"]


def test_tags_are_immutable_and_readable(two_versions):
    arch, r1, r2 = two_versions
    res = runner.invoke(app, ["tag", "v1", "--at", r1.snapshot, "--archive", str(arch)])
    assert res.exit_code == 0, res.output
    res = runner.invoke(app, ["tag", "v1", "--archive", str(arch)])
    assert res.exit_code == 1 and "already exists" in res.stderr
    assert Archive.open(arch).tags() == {"v1": r1.snapshot}
    res = runner.invoke(app, ["runs", "--json", "--at", "v1", "--archive", str(arch)])
    assert [r["run_id"] for r in json.loads(res.stdout)] == ["tiny-run"]
    res = runner.invoke(app, ["runs", "--json", "--archive", str(arch)])
    assert [r["run_id"] for r in json.loads(res.stdout)] == ["second-run", "tiny-run"]
    res = runner.invoke(app, ["show", "second-run", "--at", r1.snapshot, "--archive", str(arch)])
    assert res.exit_code == 1 and "no run" in res.stderr


def test_unknown_ref(two_versions):
    arch, *_ = two_versions
    res = runner.invoke(app, ["runs", "--at", "nosuchtag", "--archive", str(arch)])
    assert res.exit_code == 1 and "unknown version" in res.stderr
    with pytest.raises(NotFoundError, match="unknown version"):
        Archive.open(arch).read("ZZZZZZZZZZZZZZZZZZZZ")


def test_failed_transaction_commits_nothing(two_versions):
    arch, *_ = two_versions
    a = Archive.open(arch)
    head = a.head()
    with pytest.raises(RuntimeError):
        with a.transaction("half", command="test") as root:
            root.require_group("runs/half-written").attrs["x"] = 1
            raise RuntimeError("boom")
    assert a.head() == head
    assert "half-written" not in layout.run_ids(Archive.open(arch).read().root)


def test_bad_tag_name(two_versions):
    arch, *_ = two_versions
    res = runner.invoke(app, ["tag", "../x", "--archive", str(arch)])
    assert res.exit_code == 1 and "not a valid name" in res.stderr


def test_gc_keeps_tagged_versions(two_versions):
    arch, r1, r2 = two_versions
    a = Archive.open(arch)
    a.create_tag("keep", r1.snapshot)
    res = runner.invoke(app, ["gc", "--older-than-days", "0", "--dry-run", "--json", "--archive", str(arch)])
    assert res.exit_code == 0, res.output
    assert r1.snapshot not in json.loads(res.stdout)["expire_candidates"]
    res = runner.invoke(app, ["gc", "--older-than-days", "0", "--archive", str(arch)])
    assert res.exit_code == 0, res.output
    a = Archive.open(arch)
    assert [r for r in layout.run_ids(a.read("keep").root)] == ["tiny-run"]
    assert layout.run_ids(a.read().root) == ["second-run", "tiny-run"]


def test_tag_refused_on_bad_ref(two_versions):
    arch, *_ = two_versions
    with pytest.raises((ArchiveError, NotFoundError)):
        Archive.open(arch).create_tag("t", "nosuchref")
