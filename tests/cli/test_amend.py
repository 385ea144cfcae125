"""`heaparchive amend RUN_ID [--meta FILE] [--rig-log FILE]`: a new commit, the old version kept, products
going stale exactly when what they depend on changed; refusals leave the archive exactly as it was."""

from __future__ import annotations

import json

import pytest
from typer.testing import CliRunner

from heaparchive._cli.app import app
from heaparchive.operations.amend import amend
from heaparchive.archive import layout
from heaparchive.archive.repo import Archive
from heaparchive.pipeline import provenance as prov
from heaparchive.pipeline.process import plan_run
from heaparchive.pipeline.spec import load_spec
from helpers import one_error_line, write_meta

runner = CliRunner()


@pytest.fixture
def arch(tiny_archive):
    """tiny-run ingested with its rig log, with products whose keys are current for the quick pipeline."""
    path = tiny_archive
    a = Archive.open(path)
    spec = load_spec("quick")
    rp = plan_run(a.read().root, "tiny-run", spec)
    with a.transaction("process tiny-run", command="test") as root:
        g = layout.run_group(root, "tiny-run")
        p = prov.build(spec, input_sha256=g.attrs["ingest"]["video_sha256"], m_key=rp.m_key, a_key=rp.a_key,
                       input_snapshot=a.head(), measure_reused=False)
        layout.write_products(g, measure=None, series={"t": (("t",), [0.0, 1.0], "s", "t")},
                              summary={"run_id": "tiny-run", "regime": "continuous"}, provenance=p, coords={})
    rp = plan_run(a.read().root, "tiny-run", spec)
    assert not rp.measure and not rp.analysis
    return path


def _state(path):
    a = Archive.open(path)
    info = layout.run_info(a.read().root, "tiny-run")
    return a.head(), len(a.history()), info["metadata"], info["ingest"]


def _amend(path, *args):
    return runner.invoke(app, ["amend", "tiny-run", *map(str, args), "--archive", str(path)])


def test_amend_rig_log_new_commit_old_kept_analysis_stale(arch, tmp_path, tiny_run):
    before = _state(arch)
    log = tmp_path / "fixed.rig.csv"
    log.write_text("t_s,event,container_cm\n0.0,position,1.55\n0.3,motor_step,1.85\n")
    res = _amend(arch, "--rig-log", log, "--json")
    assert res.exit_code == 0, res.output
    out = json.loads(res.stdout)
    assert out["status"] == "amended" and out["changed"] == ["rig_log"] and out["stale"] == ["analysis"]
    a = Archive.open(arch)
    g = layout.run_group(a.read().root, "tiny-run")
    assert list(layout.read_rig(g).container_cm) == [1.55, 1.85]
    assert b"".join(layout.read_bytes(g["raw/rig_log"])) == log.read_bytes()
    assert g.attrs["ingest"]["rig_log_name"] == "fixed.rig.csv"
    assert g.attrs["ingest"]["amended"][-1]["previous_snapshot"] == before[0]
    old = layout.run_group(a.read(before[0]).root, "tiny-run")  # the run as it was, still readable
    assert list(layout.read_rig(old).container_cm) == [1.65, 1.65, 1.95]
    assert b"".join(layout.read_bytes(old["raw/rig_log"])) == tiny_run[2].read_bytes()
    assert a.history()[0].message == "amend tiny-run: rig_log" and a.history()[0].metadata["command"] == "amend"


def test_amend_metadata(arch, tmp_path):
    notes = write_meta(tmp_path / "notes.json", notes="the hopper was refilled at 10 s")
    res = _amend(arch, "--meta", notes, "--json")
    assert res.exit_code == 0, res.output
    assert json.loads(res.stdout)["stale"] == []  # notes: products stay current
    cam = write_meta(tmp_path / "cam.json", camera__px_per_cm=11.0)
    res = _amend(arch, "--meta", cam)
    assert res.exit_code == 0, res.output
    assert "amended metadata" in res.stdout and "products stale (measure, analysis)" in res.stdout
    assert _state(arch)[2]["camera"]["px_per_cm"] == 11.0
    before = _state(arch)
    res = _amend(arch, "--meta", cam)
    assert res.exit_code == 0 and "unchanged" in res.stdout
    assert _state(arch) == before


@pytest.mark.parametrize("what,content,match", [
    ("--meta", {"run_id": "another-id"}, "a run's id cannot change"),
    ("--meta", {"camera__floor_row_px": 5000}, "camera.floor_row_px"),
    ("--meta", {"feed__h_cm": 6.0}, "below feed.h_cm = 6 cm"),   # the stored rig log no longer fits
    ("--meta", {"feed__mode": "sometimes"}, "feed.mode"),
    ("--rig-log", "t_s,event,container_cm\n0.0,position,0.2\n", "below feed.h_cm = 1.5 cm"),
    ("--rig-log", "t_s,event,container_cm\n5.0,position,1.6\n", "is it this run's log"),
    ("--rig-log", "t_s,container_cm\n0,1.6\n", "missing column"),
])
def test_refused_amend_leaves_the_archive_unchanged(arch, tmp_path, what, content, match):
    if what == "--meta":
        path = write_meta(tmp_path / "m.json", **content)
    else:
        path = tmp_path / "r.csv"
        path.write_text(content)
    before = _state(arch)
    one_error_line(_amend(arch, what, path), match)
    assert _state(arch) == before


def test_amend_needs_something_and_an_existing_run(arch, tmp_path):
    one_error_line(_amend(arch), "give --meta FILE and/or --rig-log FILE")
    res = runner.invoke(app, ["amend", "no-such-run", "--meta", str(write_meta(tmp_path / "m.json")),
                              "--archive", str(arch)])
    one_error_line(res, "no run 'no-such-run'")
    with pytest.raises(Exception, match="no run"):
        amend(arch, "nope", meta_path=tmp_path / "m.json")
