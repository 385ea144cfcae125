"""Selection refusals, OUTDIR safety (no partial bundle, --force), and file names that cannot escape."""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest
from typer.testing import CliRunner

from heaparchive._cli.app import app
from heaparchive.archive import layout
from heaparchive.archive.repo import Archive
from heaparchive.errors import InputError
from heaparchive.export import export_bundle, verify_bundle
from heaparchive.export.names import check_file_name, check_run_id
from helpers import one_error_line

runner = CliRunner()




def _export(env, out, *args):
    return runner.invoke(app, ["export", str(out), *map(str, args), "--archive", str(env["archive"])])


def _no_partial(parent):
    assert not [p for p in parent.iterdir() if ".partial-" in p.name or ".old-" in p.name]


def test_unprocessed_run_named_is_refused(archive_env, tmp_path):
    one_error_line(_export(archive_env, tmp_path / "b", "--runs", "raw-only"),
                    "run 'raw-only' is not processed yet")
    one_error_line(_export(archive_env, tmp_path / "b", "--runs", "tiny-run", "--runs", "nope"), "no run 'nope'")
    assert not (tmp_path / "b").exists()
    _no_partial(tmp_path)


def test_where_selects(archive_env, tmp_path):
    res = runner.invoke(app, ["export", str(tmp_path / "b"), "--where", 'mode == "variable"', "--json",
                              "--archive", str(archive_env["archive"])])
    assert res.exit_code == 0, res.output
    assert json.loads(res.stdout)["runs"] == ["frames-run"]
    one_error_line(_export(archive_env, tmp_path / "c", "--where", 'F_in_cm2_s > 100'), "nothing to export")
    one_error_line(_export(archive_env, tmp_path / "c", "--where", 'nonsense > 1'), "unknown column")
    res = _export(archive_env, tmp_path / "d", "--format", "xls")
    assert res.exit_code == 2


def test_runs_and_where_together_and_text_output(archive_env, tmp_path):
    res = _export(archive_env, tmp_path / "b", "--runs", "tiny-run", "--runs", "frames-run", "--where",
                  'regime == "intermittent"')
    assert res.exit_code == 0, res.output
    assert "note: frames-run not exported: excluded by --where" in res.stderr
    assert "1 run(s)" in res.stdout and "netcdf" in res.stdout
    assert [p.name for p in (tmp_path / "b" / "runs").iterdir()] == ["tiny-run.nc"]
    res = _export(archive_env, tmp_path / "c")
    assert res.exit_code == 0 and "note: raw-only not exported: not processed yet" in res.stderr


def test_non_empty_outdir_refused_then_forced(archive_env, tmp_path):
    """--force replaces an earlier bundle, never a folder with anything else in it (issue 28)."""
    out = tmp_path / "b"
    out.mkdir()
    (out / "keep.txt").write_text("mine")
    one_error_line(_export(archive_env, out, "--runs", "tiny-run"), "it holds keep.txt (no manifest of an earlier export)")
    one_error_line(_export(archive_env, out, "--runs", "tiny-run", "--force"), "refusing to replace")
    assert (out / "keep.txt").read_text() == "mine" and [p.name for p in out.iterdir()] == ["keep.txt"]
    out = tmp_path / "c"
    assert _export(archive_env, out, "--runs", "tiny-run").exit_code == 0
    one_error_line(_export(archive_env, out, "--runs", "tiny-run"), "holds an earlier export (pass --force")
    res = _export(archive_env, out, "--runs", "tiny-run", "--force")
    assert res.exit_code == 0, res.output
    verify_bundle(out)
    (out / "notes.txt").write_text("mine")
    one_error_line(_export(archive_env, out, "--force"), "it holds notes.txt that no earlier export wrote")
    (out / "notes.txt").unlink()
    (out / "README.txt").write_text("edited")
    one_error_line(_export(archive_env, out, "--force"), "README.txt changed since the export wrote it")
    assert (out / "README.txt").read_text() == "edited"
    _no_partial(tmp_path)
    (tmp_path / "afile").write_text("x")
    one_error_line(_export(archive_env, tmp_path / "afile", "--force"), "is not a folder")


def test_force_never_replaces_another_archive_or_a_report(archive_env, tmp_path):
    """Not the archive selected, nor any other (the demo's), nor another command's output."""
    other = tmp_path / "demo-out"
    other.mkdir()
    _mini_archive(other / "archive", "r1")
    for target, match in ((other / "archive", "a heaparchive archive"), (other, "a heaparchive archive (archive/)")):
        one_error_line(_export(archive_env, target, "--runs", "tiny-run", "--force"), match)
    assert Archive.open(other / "archive").read().root["runs/r1"] is not None
    site = tmp_path / "site"
    assert runner.invoke(app, ["report", str(site), "--archive", str(archive_env["archive"])]).exit_code == 0
    one_error_line(_export(archive_env, site, "--runs", "tiny-run", "--force"), "no manifest of an earlier export")
    assert (site / "index.html").is_file()


def test_empty_outdir_is_fine(archive_env, tmp_path):
    (tmp_path / "b").mkdir()
    assert _export(archive_env, tmp_path / "b", "--runs", "tiny-run").exit_code == 0


def test_failure_leaves_no_partial_bundle(archive_env, tmp_path, monkeypatch):
    import heaparchive.export.bundle as bundle

    def boom(*a, **k):
        raise RuntimeError("disk full")

    monkeypatch.setitem(bundle.WRITERS, "netcdf", replace(bundle.WRITERS["netcdf"], write_summary=boom))
    with pytest.raises(RuntimeError):
        export_bundle(archive_env["archive"], tmp_path / "b")
    assert not (tmp_path / "b").exists()
    _no_partial(tmp_path)
    # an existing bundle survives a failed --force replacement
    monkeypatch.undo()
    export_bundle(archive_env["archive"], tmp_path / "b", runs=["tiny-run"])
    before = (tmp_path / "b" / "manifest.json").read_bytes()
    monkeypatch.setitem(bundle.WRITERS, "netcdf", replace(bundle.WRITERS["netcdf"], write_summary=boom))
    with pytest.raises(RuntimeError):
        export_bundle(archive_env["archive"], tmp_path / "b", force=True)
    assert (tmp_path / "b" / "manifest.json").read_bytes() == before
    verify_bundle(tmp_path / "b")
    _no_partial(tmp_path)


# ---- a hand-made archive with hostile names ------------------------------------------------
def _mini_archive(path, run_id, *, video_name="v.avi", processed=True):
    arch = Archive.open(path, create=True)
    data = f"not really a video: {run_id}".encode()
    import hashlib

    sha = hashlib.sha256(data).hexdigest()

    def raw_writer(raw):
        layout.write_bytes(raw, "video", [data], len(data), sha256=sha, filename=video_name)

    with arch.transaction("mini", command="test") as root:
        g = layout.write_run_inputs(root, run_id, meta={"date": "2026-01-01", "feed": {"mode": "fixed", "h_cm": 1}},
                                    ingest={"video_sha256": sha, "video_name": video_name, "rig_log_sha256": None},
                                    video={"n_frames": 3, "fps": 30.0}, t_video_s=np.arange(3) / 30,
                                    pts=np.arange(3), keyframe=np.ones(3, bool), raw_writer=raw_writer, rig=None,
                                    rig_bytes=None)
        if processed:
            layout.write_products(g, measure=None, series={"t": (("t",), np.arange(3.0), "s", "t"),
                                                           "X": (("t",), np.ones(3), "cm", "base length")},
                                  summary={"run_id": run_id, "regime": "continuous"}, provenance={}, coords={})
    return arch, data


def test_raw_file_name_cannot_escape(tmp_path):
    arch, data = _mini_archive(tmp_path / "arch", "evil-names", video_name="../../escaped.avi")
    out = tmp_path / "out" / "b"
    export_bundle(arch, out, with_raw=True)
    assert (out / "raw" / "evil-names" / "video.bin").read_bytes() == data
    assert not list(tmp_path.rglob("escaped.avi"))
    verify_bundle(out)


def test_unsafe_run_id_refused(tmp_path):
    _mini_archive(tmp_path / "arch", "..hidden")
    with pytest.raises(InputError, match="cannot be used as a file name"):
        export_bundle(tmp_path / "arch", tmp_path / "b", runs=["..hidden"])
    with pytest.raises(InputError, match="none exportable"):
        export_bundle(tmp_path / "arch", tmp_path / "b")
    assert not (tmp_path / "b").exists()


def test_reserved_run_id_is_skipped_and_the_others_exported(tmp_path):
    """A run stored as `con` (ingest refuses such ids now; older archives may hold one) does not block the rest."""
    _mini_archive(tmp_path / "arch", "CON.txt")
    _mini_archive(tmp_path / "arch", "good-run")
    res = _export({"archive": tmp_path / "arch"}, tmp_path / "b", "--json")
    assert res.exit_code == 0, res.output
    out = json.loads(res.stdout)
    assert out["runs"] == ["good-run"]
    assert out["skipped"][0]["run_id"] == "CON.txt" and "reserved device name on Windows" in \
        out["skipped"][0]["reason"]
    assert (tmp_path / "b" / "runs" / "good-run.nc").is_file()
    res = _export({"archive": tmp_path / "arch"}, tmp_path / "c", "--runs", "CON.txt")
    one_error_line(res, "reserved device name on Windows")
    assert not (tmp_path / "c").exists()


def test_force_never_replaces_the_archive(tmp_path):
    (tmp_path / "box").mkdir()
    _mini_archive(tmp_path / "box" / "arch", "r1")
    res = runner.invoke(app, ["export", str(tmp_path / "box"), "--force", "--archive", str(tmp_path / "box" / "arch")])
    one_error_line(res, "a heaparchive archive (arch/)")
    assert Archive.open(tmp_path / "box" / "arch").read().root["runs/r1"] is not None
    res = runner.invoke(app, ["export", str(tmp_path / "box" / "arch" / "b"), "--archive", str(tmp_path / "box" / "arch")])
    one_error_line(res, "inside the archive")


@pytest.mark.parametrize("bad", ["../x", "a/b", ".hidden", "", "x" * 65, "con", "a b", "a\\b"])
def test_check_run_id_rejects(bad):
    with pytest.raises(InputError):
        check_run_id(bad)


@pytest.mark.parametrize("bad", ["..", ".", "a/b", "a\\b", "..\\x", "x\x00", ".bashrc", "NUL.txt", 7, None])
def test_check_file_name_rejects(bad):
    with pytest.raises(InputError):
        check_file_name(bad)


def test_check_names_accept():
    assert check_run_id("2026-03-14-F268-h15") == "2026-03-14-F268-h15"
    assert check_file_name("frame_0001.png") == "frame_0001.png"
