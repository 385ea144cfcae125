"""Batch ingest of a folder by file stem: good runs committed, bad ones named, exit 1, re-runs cheap."""

from __future__ import annotations

import json

import pytest
from typer.testing import CliRunner

from heaparchive._cli.app import app
from heaparchive.archive import layout
from heaparchive.archive.repo import Archive
from helpers import write_frames, write_meta
from heap_scenes import check_run_complete

runner = CliRunner()


def _state(arch):
    a = Archive.open(arch)
    return a.head(), layout.run_ids(a.read().root)


@pytest.fixture
def folder(tmp_path, scenes):
    """Three good runs, one with bad metadata, one metadata file without a video, one truncated video."""
    d = scenes.folder(tmp_path / "runs", [1, 2, 3])
    good = json.loads((d / "s1.json").read_text())
    bad = dict(good, run_id="bad-meta")
    del bad["cell"]
    (d / "bad.json").write_text(json.dumps(bad))
    (d / "bad.avi").write_bytes((d / "s2.avi").read_bytes()[:1000] + b"x")  # would fail too, but meta first
    (d / "orphan.json").write_text(json.dumps(dict(good, run_id="orphan")))
    data = (d / "s3.avi").read_bytes()
    (d / "cut.avi").write_bytes(data[: len(data) // 2])
    (d / "cut.json").write_text(json.dumps(dict(good, run_id="cut-run")))
    return d


def test_good_runs_committed_bad_named_exit_1(folder, tmp_path, scenes):
    arch = tmp_path / "arch"
    res = runner.invoke(app, ["ingest", str(folder), "--archive", str(arch)])
    assert res.exit_code == 1, res.output
    good = sorted(scenes.get(i).run_id for i in (1, 2, 3))
    head, ids = _state(arch)
    assert ids == good
    root = Archive.open(arch).read().root
    for i in (1, 2, 3):
        check_run_complete(root, scenes.get(i).run_id, scenes.get(i).video.read_bytes())
    hist = Archive.open(arch).history()
    assert sorted(v.metadata.get("run_id") for v in hist if v.metadata.get("command") == "ingest") == good
    err = res.stderr.splitlines()
    assert any(ln.startswith("bad: failed") and "cell" in ln for ln in err), err
    assert any(ln.startswith("orphan: failed") and "no video found" in ln for ln in err), err
    assert any(ln.startswith("cut: failed") for ln in err), err
    assert "Traceback" not in res.output
    for rid in good:
        assert f"{rid}: ingested" in res.stdout
    assert res.stdout.strip().splitlines()[-1] == "3 ingested, 0 already in the archive, 3 failed"


def test_json_report_and_rerun_skips_archived(folder, tmp_path, scenes, monkeypatch):
    arch = tmp_path / "arch"
    res = runner.invoke(app, ["ingest", str(folder), "--json", "--archive", str(arch)])
    assert res.exit_code == 1
    out = json.loads(res.stdout)
    assert sorted(out["failed"]) == ["bad", "cut", "orphan"]
    assert out["counts"] == {"ingested": 3, "exists": 0, "failed": 3}
    by_stem = {r["stem"]: r for r in out["runs"]}
    assert by_stem["s1"]["status"] == "ingested" and by_stem["s1"]["run_id"] == scenes.get(1).run_id
    assert by_stem["s1"]["snapshot"] and by_stem["bad"]["error"]
    before = _state(arch)

    # already archived runs cost only a hash: no demux of their videos
    import heaparchive.inputs.video as vid

    def no_probe(*a, **k):
        raise AssertionError("probe called for an archived video")

    for p in folder.glob("*.json"):
        if p.stem in ("bad", "orphan", "cut"):
            p.unlink()
    monkeypatch.setattr(vid, "probe", no_probe)
    res = runner.invoke(app, ["ingest", str(folder), "--json", "--archive", str(arch)])
    assert res.exit_code == 0, res.output
    out = json.loads(res.stdout)
    assert [r["status"] for r in out["runs"]] == ["exists"] * 3 and out["failed"] == []
    assert out["runs"][0]["n_frames"] == scenes.get(1).n_frames
    assert _state(arch) == before


def test_frame_folder_run_and_empty_folder(tmp_path):
    d = tmp_path / "runs"
    d.mkdir()
    arch = tmp_path / "arch"
    res = runner.invoke(app, ["ingest", str(d), "--archive", str(arch)])
    assert res.exit_code == 0 and "no runs found" in res.stderr
    write_frames(d / "fr", n=6)
    write_meta(d / "fr.json", run_id="frames-run", camera__fps=30, camera__floor_row_px=40)
    res = runner.invoke(app, ["ingest", str(d), "--archive", str(arch)])
    assert res.exit_code == 0, res.output
    assert _state(arch)[1] == ["frames-run"]


def test_missing_folder_is_one_line(tmp_path):
    res = runner.invoke(app, ["ingest", str(tmp_path / "nope"), "--archive", str(tmp_path / "a")])
    assert res.exit_code == 1
    assert res.stderr.strip().splitlines() == [f"error: ingest: {tmp_path / 'nope'} not found"]
    assert not (tmp_path / "a").exists()
