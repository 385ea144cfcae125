"""The bundle describes itself (manifest, SHA256SUMS, README, schemas) and `verify` re-checks it."""

from __future__ import annotations

import hashlib
import json
import shutil

import pytest
import xarray as xr
from typer.testing import CliRunner

from heaparchive._cli.app import app
from heaparchive.archive.repo import Archive
from heaparchive.archive import layout
from heaparchive.resources import data_dir
from helpers import one_error_line

runner = CliRunner()


def _sha(p):
    return hashlib.sha256(p.read_bytes()).hexdigest()




@pytest.mark.parametrize("fmt", ["netcdf", "csv", "zarr"])
def test_manifest_lists_every_file(bundles, archive_env, fmt):
    out = bundles[fmt].outdir
    m = json.loads((out / "manifest.json").read_text())
    on_disk = sorted(p.relative_to(out).as_posix() for p in out.rglob("*") if p.is_file())
    assert sorted(e["path"] for e in m["files"]) == [p for p in on_disk if p != "manifest.json"]
    for e in m["files"]:
        assert e["size"] == (out / e["path"]).stat().st_size and e["sha256"] == _sha(out / e["path"])
    arch = Archive.open(archive_env["archive"])
    assert m["archive"]["snapshot"] == arch.head() and m["archive"]["tag"] is None
    assert m["code_version"] and m["export"]["format"] == fmt
    root = arch.read().root
    for r in m["runs"]:
        info = layout.run_info(root, r["run_id"])
        assert r["provenance"] == info["provenance"] and r["summary"] == info["summary"]
        assert r["input_sha256"] == info["ingest"]["video_sha256"]
    for f in data_dir("schemas").glob("*.json"):
        assert (out / "schemas" / f.name).read_bytes() == f.read_bytes()
    sums = (out / "SHA256SUMS").read_text().splitlines()
    assert {ln.split("  ", 1)[1]: ln.split("  ", 1)[0] for ln in sums} == \
        {e["path"]: e["sha256"] for e in m["files"] if e["path"] != "SHA256SUMS"}
    readme = (out / "README.txt").read_text()
    assert "Continuous to intermittent flows in growing granular heaps" in readme and m["archive"]["snapshot"] in readme


def test_export_at_tag_records_it(archive_env, tmp_path):
    arch = Archive.open(archive_env["archive"])
    out = tmp_path / "b"
    res = runner.invoke(app, ["export", str(out), "--at", "v1", "--archive", str(archive_env["archive"]), "--json"])
    assert res.exit_code == 0, res.output
    d = json.loads(res.stdout)
    assert d["snapshot"] == arch.tags()["v1"] and d["tags"] == ["v1"] and d["runs"] == ["tiny-run"]
    m = json.loads((out / "manifest.json").read_text())
    assert m["archive"]["tag"] == "v1" and m["archive"]["snapshot"] == arch.tags()["v1"]
    assert {s["run_id"] for s in m["skipped"]} == {"frames-run", "raw-only"}  # not processed at v1
    with xr.open_dataset(out / "runs" / "tiny-run.nc") as ds:
        assert ds.attrs["archive_tag"] == "v1" and "--at v1" in ds.attrs["history"]


def test_with_raw_is_bit_exact(archive_env, tmp_path):
    out = tmp_path / "b"
    res = runner.invoke(app, ["export", str(out), "--runs", "tiny-run,frames-run", "--with-raw", "--format", "csv",
                              "--archive", str(archive_env["archive"])])
    assert res.exit_code == 0, res.output
    assert (out / "raw/tiny-run/tiny.avi").read_bytes() == archive_env["video"].read_bytes()
    assert (out / "raw/tiny-run/tiny.rig.csv").read_bytes() == archive_env["rig"].read_bytes()
    frames = sorted(archive_env["frames"].iterdir())
    got = sorted((out / "raw/frames-run/frames_dir").iterdir())
    assert [p.name for p in got] == [p.name for p in frames]
    assert all(a.read_bytes() == b.read_bytes() for a, b in zip(got, frames))
    m = json.loads((out / "manifest.json").read_text())
    assert {r["run_id"]: len(r["raw"]) for r in m["runs"]} == {"tiny-run": 2, "frames-run": 8}
    assert runner.invoke(app, ["verify", str(out)]).exit_code == 0


def test_verify_ok(bundles):
    res = runner.invoke(app, ["verify", str(bundles["zarr"].outdir), "--json"])
    assert res.exit_code == 0, res.output
    d = json.loads(res.stdout)
    assert d["ok"] and d["files"] == len(json.loads((bundles["zarr"].outdir / "manifest.json").read_text())["files"]) + 1


@pytest.fixture
def copy(bundles, tmp_path):
    dst = tmp_path / "copy"
    shutil.copytree(bundles["netcdf"].outdir, dst)
    return dst


def test_verify_changed_byte(copy):
    p = copy / "runs" / "tiny-run.nc"
    b = bytearray(p.read_bytes())
    b[len(b) // 2] ^= 0xFF
    p.write_bytes(bytes(b))
    one_error_line(runner.invoke(app, ["verify", str(copy)]), "runs/tiny-run.nc has changed")


def test_verify_truncated(copy):
    p = copy / "summary.nc"
    p.write_bytes(p.read_bytes()[:-1])
    one_error_line(runner.invoke(app, ["verify", str(copy)]), "summary.nc has")


def test_verify_missing_and_extra(copy):
    (copy / "schemas" / "pipeline.schema.json").unlink()
    one_error_line(runner.invoke(app, ["verify", str(copy)]), "missing file schemas/pipeline.schema.json")
    shutil.copyfile(data_dir("schemas") / "pipeline.schema.json", copy / "schemas" / "pipeline.schema.json")
    assert runner.invoke(app, ["verify", str(copy)]).exit_code == 0
    (copy / "runs" / "notes.txt").write_text("mine")
    one_error_line(runner.invoke(app, ["verify", str(copy)]), "unexpected file runs/notes.txt")


def test_verify_symlink_and_escape(copy, tmp_path):
    outside = tmp_path / "outside.txt"
    outside.write_text("x")
    m = json.loads((copy / "manifest.json").read_text())
    m["files"].append({"path": "../outside.txt", "size": 1, "sha256": _sha(outside)})
    (copy / "manifest.json").write_text(json.dumps(m))
    one_error_line(runner.invoke(app, ["verify", str(copy)]), "not a safe relative path")
    m["files"][-1]["path"] = "link.txt"
    (copy / "manifest.json").write_text(json.dumps(m))
    (copy / "link.txt").symlink_to(outside)
    one_error_line(runner.invoke(app, ["verify", str(copy)]), "link.txt is a symbolic link")


def test_verify_not_a_bundle(tmp_path, copy):
    one_error_line(runner.invoke(app, ["verify", str(tmp_path / "nope")]), "is not a folder")
    (tmp_path / "empty").mkdir()
    one_error_line(runner.invoke(app, ["verify", str(tmp_path / "empty")]), "no manifest.json")
    (copy / "manifest.json").write_text("{not json")
    one_error_line(runner.invoke(app, ["verify", str(copy)]), "manifest.json cannot be read")
