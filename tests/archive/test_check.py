"""`heaparchive check` finds a byte flipped in a raw chunk on disk, names the run and how to restore;
`process` refuses the damaged video naming `heaparchive check`; `ingest --repair` restores it (issue 28)."""

from __future__ import annotations

import json
import shutil

from typer.testing import CliRunner

from heaparchive._cli.app import app
from helpers import write_meta, write_video

runner = CliRunner()


def _cli(*args):
    return runner.invoke(app, [str(a) for a in args])


def _flip_raw_byte(arch):
    """Flip one byte in the middle of the largest chunk file (the raw video's)."""
    chunk = max((arch / "icechunk" / "chunks").iterdir(), key=lambda p: p.stat().st_size)
    data = bytearray(chunk.read_bytes())
    data[len(data) // 2] ^= 0xFF
    chunk.write_bytes(bytes(data))


def test_check_finds_a_flipped_byte_and_repair_restores(tmp_path):
    video = write_video(tmp_path / "v.avi", n=20)
    meta = write_meta(tmp_path / "m.json", run_id="r1")
    other = write_video(tmp_path / "w.avi", n=12, seed=4)
    arch = tmp_path / "arch"
    assert _cli("ingest", other, "--meta", write_meta(tmp_path / "w.json", run_id="r2"), "--archive", arch).exit_code == 0
    assert _cli("ingest", video, "--meta", meta, "--archive", arch).exit_code == 0
    assert _cli("tag", "v1", "--archive", arch).exit_code == 0
    res = _cli("check", "--deep", "--archive", arch)
    assert res.exit_code == 0 and res.stdout.startswith("OK: 2 run(s)"), res.output

    _flip_raw_byte(arch)
    assert _cli("check", "--archive", arch).exit_code == 0  # fast: metadata and sizes, not the bytes
    res = _cli("check", "--deep", "--archive", arch, "--json")
    assert res.exit_code == 1
    doc = json.loads(res.stdout)
    assert doc["ok"] is False and doc["deep"] is True and doc["runs_checked"] == 2
    assert [d["run_id"] for d in doc["damaged"]] == ["r1"]
    assert "raw/video: sha256" in doc["damaged"][0]["problems"][0]
    assert "--repair" in doc["restore"] and "backup" in doc["restore"]
    res = _cli("check", "--deep", "--archive", arch)
    assert res.exit_code == 1 and "damaged: run r1: raw/video: sha256" in res.stderr and "Traceback" not in res.output

    shutil.rmtree(arch / "cache", ignore_errors=True)
    res = _cli("process", "r1", "--archive", arch)
    assert res.exit_code == 1
    failed = [ln for ln in res.stderr.splitlines() if "FAILED" in ln]
    assert len(failed) == 1 and "run `heaparchive check`" in failed[0], res.stderr

    res = _cli("ingest", video, "--meta", meta, "--repair", "--archive", arch)
    assert res.exit_code == 0 and "stored video rewritten" in res.stdout, res.output
    res = _cli("check", "--deep", "--archive", arch, "--json")  # the tip is whole again (tags: resolved, not re-hashed)
    assert res.exit_code == 0 and json.loads(res.stdout)["damaged"] == [], res.output


def test_check_names_a_catalog_out_of_step_and_a_missing_manifest(tmp_path):
    from heaparchive.archive import catalog
    from heaparchive.archive.repo import Archive

    arch = tmp_path / "arch"
    video = write_video(tmp_path / "v.avi", n=8)
    assert _cli("ingest", video, "--meta", write_meta(tmp_path / "m.json", run_id="r1"), "--archive", arch).exit_code == 0
    a = Archive.open(arch)
    with a.transaction("tamper", command="test") as root:  # a catalog entry that says something else
        entries = catalog.read(root)
        entries["r1"]["mode"] = "variable"
        table = root["catalog/entries"]
        table[catalog.bucket("r1")] = json.dumps({"r1": entries["r1"]})
    res = _cli("check", "--archive", arch)
    assert res.exit_code == 1 and "run r1: catalog: its entry differs" in res.stderr, res.output
    manifest = next((arch / "icechunk" / "manifests").iterdir())
    manifest.unlink()
    res = _cli("check", "--archive", arch)
    assert res.exit_code == 1 and "Traceback" not in res.output
