"""Versions with processed runs: commit metadata, `--at` on show/runs/export, gc keeping tags, recovery."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest
from typer.testing import CliRunner

from heaparchive import __version__
from heaparchive._cli.app import app
from heaparchive.archive import layout
from heaparchive.archive.repo import Archive
from heaparchive.operations.ingest import ingest
from heaparchive.pipeline.process import process
from heaparchive.pipeline.spec import load_spec
from heap_scenes import products, raw_video

runner = CliRunner()


def _cli(*args):
    res = runner.invoke(app, [*map(str, args)])
    assert res.exit_code == 0, res.output
    return res


@pytest.fixture(scope="module")
def _versioned(tmp_path_factory, scenes):
    arch = tmp_path_factory.mktemp("versioned") / "arch"
    s1, s2 = scenes.get(1), scenes.get(2)
    r1 = ingest(arch, s1.video, s1.meta, s1.rig_log)
    [q] = process(arch, None, load_spec("quick"), keep_going=False)
    Archive.open(arch).create_tag("quick-v", q.snapshot)
    [s] = process(arch, None, load_spec("standard"), keep_going=False)
    r2 = ingest(arch, s2.video, s2.meta, s2.rig_log)
    return arch, r1.run_id, r2.run_id, q, s


@pytest.fixture
def versioned(_versioned, tmp_path):
    """r1 processed with quick (tagged 'quick-v'), then with standard; r2 ingested after.
    Each test gets its own copy of the folder (a copy is a full backup of an archive)."""
    src, *rest = _versioned
    arch = tmp_path / "arch"
    shutil.copytree(src, arch)
    return (arch, *rest)


def test_process_commit_carries_command_user_pipeline_code(versioned):
    arch, rid1, rid2, q, s = versioned
    hist = {v.id: v for v in Archive.open(arch).history()}
    for rep, name in ((q, "quick"), (s, "standard")):
        md = hist[rep.snapshot].metadata
        assert md["command"] == "process" and md["run_id"] == rid1
        assert md["pipeline"] == name and md["pipeline_sha256"] == load_spec(name).sha256
        assert md["code_version"] == __version__ and md["user"]
        assert hist[rep.snapshot].message == f"process {rid1} with pipeline {name}"
    log = json.loads(_cli("log", "--json", "--archive", arch).stdout)
    assert [e["metadata"]["command"] for e in log[:4]] == ["ingest", "process", "process", "ingest"]


def test_show_runs_export_at_a_tag(versioned, tmp_path):
    arch, rid1, rid2, q, s = versioned
    old = json.loads(_cli("show", rid1, "--at", "quick-v", "--json", "--archive", arch).stdout)
    new = json.loads(_cli("show", rid1, "--json", "--archive", arch).stdout)
    assert old["provenance"]["pipeline"] == "quick" and new["provenance"]["pipeline"] == "standard"
    by_sid = json.loads(_cli("show", rid1, "--at", q.snapshot, "--json", "--archive", arch).stdout)
    assert by_sid["provenance"] == old["provenance"]
    assert [r["run_id"] for r in json.loads(_cli("runs", "--at", "quick-v", "--json", "--archive", arch).stdout)] == [rid1]
    assert len(json.loads(_cli("runs", "--json", "--archive", arch).stdout)) == 2
    out = tmp_path / "bundle"
    res = json.loads(_cli("export", out, "--at", "quick-v", "--format", "csv", "--json", "--archive", arch).stdout)
    assert res["snapshot"] == q.snapshot
    assert [r if isinstance(r, str) else r["run_id"] for r in res["runs"]] == [rid1]
    # quick products have no space-time diagrams; the standard ones do
    assert "measure/surface" not in products(arch, rid1, "quick-v")
    assert "measure/surface" in products(arch, rid1)


def test_gc_keeps_tagged_versions_whole_and_ingest_works_after(versioned, scenes):
    arch, rid1, rid2, q, s = versioned
    before_tag = products(arch, rid1, "quick-v")
    before_tip = products(arch, rid1)
    video = raw_video(arch, rid1, "quick-v")
    a = Archive.open(arch)
    head = a.head()
    dry = json.loads(_cli("gc", "--older-than-days", "0", "--dry-run", "--json", "--archive", arch).stdout)
    assert q.snapshot not in dry["expire_candidates"] and head not in dry["expire_candidates"]
    assert s.snapshot in dry["expire_candidates"]
    assert Archive.open(arch).head() == head  # dry run changed nothing
    res = json.loads(_cli("gc", "--older-than-days", "0", "--json", "--archive", arch).stdout)
    assert q.snapshot not in res["expired"] and head not in res["expired"]
    assert s.snapshot in res["expired"]
    a = Archive.open(arch)
    assert a.head() == head and a.tags() == {"quick-v": q.snapshot}
    after_tag, after_tip = products(arch, rid1, "quick-v"), products(arch, rid1)
    assert before_tag.keys() == after_tag.keys() and before_tip.keys() == after_tip.keys()
    for k in before_tag:
        np.testing.assert_array_equal(before_tag[k], after_tag[k])
    for k in before_tip:
        np.testing.assert_array_equal(before_tip[k], after_tip[k])
    assert raw_video(arch, rid1, "quick-v") == video
    _cli("show", rid1, "--at", "quick-v", "--archive", arch)
    # the archive goes on: ingest, process, tag
    s3 = scenes.get(3)
    r3 = ingest(arch, s3.video, s3.meta, s3.rig_log)
    assert r3.status == "ingested"
    reps = process(arch, None, load_spec("quick"), keep_going=False)
    assert {r.run_id for r in reps if r.status == "processed"} == {rid1, rid2, r3.run_id}
    _cli("tag", "after-gc", "--archive", arch)
    log = json.loads(_cli("log", "--json", "--archive", arch).stdout)
    assert log[0]["metadata"]["command"] == "process"


def test_gc_dry_run_on_fresh_archive(tiny_run, tmp_path):
    video, meta, rig = tiny_run
    arch = tmp_path / "arch"
    ingest(arch, video, meta, rig)
    res = json.loads(_cli("gc", "--dry-run", "--json", "--archive", arch).stdout)
    assert res["dry_run"] and res["expire_candidates"] == []


def test_interrupted_creation_is_redone(tmp_path, tiny_run):
    """A kill inside Repository.create leaves icechunk/ with its first snapshot but no refs: start again."""
    import icechunk

    video, meta, rig = tiny_run
    arch = tmp_path / "arch"
    arch.mkdir()
    icechunk.Repository.create(icechunk.local_filesystem_storage(str(arch / "icechunk")))
    shutil.rmtree(arch / "icechunk" / "refs")  # what a kill between its two writes leaves
    res = runner.invoke(app, ["ingest", str(video), "--meta", str(meta), "--json", "--archive", str(arch)])
    assert res.exit_code == 0, res.output
    assert json.loads(res.stdout)["status"] == "ingested"
    a = Archive.open(arch)
    assert layout.run_ids(a.read().root) == ["tiny-run"]
    assert [v.message for v in a.history()][-2:] == ["Create heaparchive archive", "Repository initialized"]


def test_archive_with_data_but_no_refs_is_not_touched(tmp_path, tiny_run):
    video, meta, rig = tiny_run
    arch = tmp_path / "arch"
    ingest(arch, video, meta, rig)
    shutil.rmtree(arch / "icechunk" / "refs")
    files = sorted(p.relative_to(arch) for p in arch.rglob("*"))
    res = runner.invoke(app, ["ingest", str(video), "--meta", str(meta), "--archive", str(arch)])
    assert res.exit_code == 1 and "holds data but no refs" in res.stderr
    assert len(res.stderr.strip().splitlines()) == 1
    assert sorted(p.relative_to(arch) for p in arch.rglob("*")) == files


def test_repository_without_layout_commit(tmp_path, tiny_run):
    """A kill between creating the repository and its first commit: reads see no runs, ingest finishes it."""
    import icechunk

    video, meta, rig = tiny_run
    arch = tmp_path / "arch"
    arch.mkdir()
    icechunk.Repository.create(icechunk.local_filesystem_storage(str(arch / "icechunk")))
    res = runner.invoke(app, ["runs", "--json", "--archive", str(arch)])
    assert res.exit_code == 0 and json.loads(res.stdout) == []
    assert runner.invoke(app, ["ingest", str(video), "--meta", str(meta), "--archive", str(arch)]).exit_code == 0
    root = Archive.open(arch).read().root
    assert root.attrs["heaparchive"]["layout_version"] == 1
    assert layout.run_ids(root) == ["tiny-run"]


def _copy_objects(src, dst):
    shutil.copytree(src, dst, dirs_exist_ok=True, ignore=lambda d, names: [n for n in names if n.startswith("refs")])


def test_backup_refs_first_then_objects_is_consistent(versioned, tmp_path, scenes):
    """The lock-free backup of docs/operations.md, with a commit landing between its two passes."""
    arch, rid1, rid2, q, s = versioned
    head = Archive.open(arch).head()
    backup = tmp_path / "backup"
    (backup / "icechunk").mkdir(parents=True)
    shutil.copytree(arch / "icechunk" / "refs", backup / "icechunk" / "refs")   # 1. refs
    s3 = scenes.get(3)
    ingest(arch, s3.video, s3.meta, s3.rig_log)                                    # a commit meanwhile
    _copy_objects(arch / "icechunk", backup / "icechunk")                          # 2. objects
    log = json.loads(_cli("log", "--json", "--archive", backup).stdout)
    assert log[0]["id"] == head
    assert [r["run_id"] for r in json.loads(_cli("runs", "--json", "--archive", backup).stdout)] == sorted([rid1, rid2])
    assert raw_video(backup, rid1, "quick-v") == raw_video(arch, rid1, "quick-v")
    for k, v in products(arch, rid1, head).items():
        np.testing.assert_array_equal(v, products(backup, rid1)[k])
    # a backup is an archive: it takes new commits
    assert ingest(backup, s3.video, s3.meta, s3.rig_log).status == "ingested"


def _recipe(name: str) -> str:
    """The python block after `<!-- recipe: NAME -->` in docs/archive-layout.md."""
    from pathlib import Path

    text = (Path(__file__).parents[2] / "docs" / "archive-layout.md").read_text()
    return text.split(f"<!-- recipe: {name} -->\n```python\n", 1)[1].split("```", 1)[0]


def test_icechunk_only_recipe_of_the_docs(versioned):
    """The doc's recipe, run as written (only the archive, run and tag changed): no heaparchive import,
    the values are the archive's, and the measure group's `frame` dimension has the video frame index."""
    arch, rid1, rid2, q, s = versioned
    Archive.open(arch).create_tag("std-v", s.snapshot)
    code = _recipe("icechunk-only")
    assert "heaparchive" not in code
    line = next(ln for ln in code.splitlines() if ln.startswith("archive, run_id, tag ="))
    ns: dict = {}
    exec(compile(code.replace(line, f"archive, run_id, tag = {str(arch)!r}, {rid1!r}, 'std-v'"), "recipe", "exec"), ns)
    want = products(arch, rid1)
    np.testing.assert_array_equal(ns["series"].X.values, want["series/X"])
    np.testing.assert_array_equal(ns["series"].t.values, want["series/t"])
    assert ns["summary"]["X_c_cm"] == Archive.open(arch).read().root[f"runs/{rid1}/products"].attrs["summary"]["X_c_cm"]
    assert ns["metadata"]["feed"]["mode"] == "fixed"
    m = ns["measure"]
    assert "frame" in m.coords and m.frame.dtype == np.int64
    tv = Archive.open(arch).read().root[f"runs/{rid1}/video/t_video_s"][:]
    np.testing.assert_array_equal(tv[m.frame.values], m.t_video_s.values)  # the index of each row's frame
    assert np.all(np.diff(m.frame.values) > 0)
    np.testing.assert_array_equal(ns["profile"].values, want["measure/surface"][-1])
