"""A full disk: every writing command ends in one line naming what it wrote and the room it needed,
exit 1, the archive exactly as it was, and the chunks of the failed write gone (issue 28).

The disk is a small tmpfs the test mounts (skipped, saying why, where mounting is not allowed)."""

from __future__ import annotations

import os
import shutil
import subprocess
import uuid
from pathlib import Path

import pytest
from typer.testing import CliRunner

from heaparchive._cli.app import app
from heaparchive.archive import layout
from heaparchive.archive.repo import Archive
from helpers import one_error_line, write_meta, write_video

runner = CliRunner()


@pytest.fixture
def small_disk(tmp_path):
    """A 6 MB tmpfs at tmp_path/disk, unmounted afterwards."""
    mnt = tmp_path / f"disk-{uuid.uuid4().hex[:6]}"
    mnt.mkdir()
    if os.geteuid() != 0 or shutil.which("mount") is None:
        pytest.skip("mounting a tmpfs needs root and mount(8)")
    r = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=6m", "tmpfs", str(mnt)], capture_output=True, text=True)
    if r.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {r.stderr.strip()}")
    try:
        yield mnt
    finally:
        subprocess.run(["umount", "-l", str(mnt)], check=False)


@pytest.fixture
def inputs(tmp_path):
    """Two videos: a small one (0.1 MB) and one of about 2.4 MB (noise: MJPEG cannot shrink it)."""
    small = write_video(tmp_path / "small.avi", n=10)
    big = write_video(tmp_path / "big.avi", n=30, size=(640, 480), seed=2)
    return (small, write_meta(tmp_path / "small.json", run_id="small")), \
        (big, write_meta(tmp_path / "big.json", run_id="big"))


def _state(arch: Path):
    a = Archive.open(arch)
    return a.head(), layout.run_ids(a.read().root), a.tags()


def _chunks(arch: Path) -> set[str]:
    return {p.name for p in (arch / "icechunk" / "chunks").iterdir()}


def _fill(disk: Path, leave: int) -> Path:
    """Fill the disk until `leave` bytes are free."""
    filler = disk / "filler"
    free = shutil.disk_usage(disk).free
    with open(filler, "wb") as fh:
        fh.write(b"\0" * max(0, free - leave))
    return filler


def _ingest(arch, video, meta):
    return runner.invoke(app, ["ingest", str(video), "--meta", str(meta), "--archive", str(arch)])


def test_ingest_refuses_at_once_when_the_room_is_short(small_disk, inputs):
    (small, small_meta), (big, big_meta) = inputs
    arch = small_disk / "arch"
    assert _ingest(arch, small, small_meta).exit_code == 0
    _fill(small_disk, 1 << 20)
    before, chunks = _state(arch), _chunks(arch)
    line = one_error_line(_ingest(arch, big, big_meta), "ingest big (big.avi): out of space")
    assert "needs about 3." in line and "free" in line and "nothing was written" in line
    assert _state(arch) == before and _chunks(arch) == chunks


def test_a_write_the_disk_cuts_short_is_undone_and_its_chunks_removed(small_disk, inputs, monkeypatch):
    """The free-space check passed (here: turned off) and the disk fills half-way through the raw video:
    one line, the archive as it was, none of the chunks written before the disk filled left behind."""
    import heaparchive.operations.ingest.run as ingest_run

    (small, small_meta), (big, big_meta) = inputs
    arch = small_disk / "arch"
    assert _ingest(arch, small, small_meta).exit_code == 0
    _fill(small_disk, 1 << 20)
    before, chunks = _state(arch), _chunks(arch)
    monkeypatch.setattr(ingest_run, "check_room", lambda *a: None)
    monkeypatch.setattr(layout, "RAW_CHUNK", 256 << 10)  # several chunks land before the disk is full
    line = one_error_line(_ingest(arch, big, big_meta), "ingest big: out of space")
    assert "needs about" in line and "the archive is unchanged" in line
    assert _state(arch) == before
    assert _chunks(arch) == chunks


def test_amend_tag_export_report_on_a_full_disk(small_disk, inputs, tmp_path):
    (small, small_meta), _ = inputs
    arch = small_disk / "arch"
    assert _ingest(arch, small, small_meta).exit_code == 0
    new_meta = write_meta(tmp_path / "amended.json", run_id="small", operator="someone else " * 2000)
    _fill(small_disk, 0)
    before = _state(arch)
    a = ["--archive", str(arch)]
    one_error_line(runner.invoke(app, ["amend", "small", "--meta", str(new_meta), *a]), "out of space")
    one_error_line(runner.invoke(app, ["tag", "v1", *a]), "tag v1: out of space")
    out = small_disk / "report"
    one_error_line(runner.invoke(app, ["report", str(out), *a]), "out of space")
    assert not out.exists() and not [p for p in small_disk.iterdir() if ".partial-" in p.name]
    assert _state(arch) == before


def test_process_refuses_when_the_cache_has_no_room_for_the_video(small_disk, inputs):
    (small, small_meta), (big, big_meta) = inputs
    arch = small_disk / "arch"
    assert _ingest(arch, big, big_meta).exit_code == 0
    _fill(small_disk, 1 << 20)
    before = _state(arch)
    res = runner.invoke(app, ["process", "big", "--archive", str(arch)])
    assert res.exit_code == 1
    lines = [ln for ln in res.stderr.splitlines() if "FAILED" in ln]
    assert len(lines) == 1 and "extracting its video into the cache: out of space" in lines[0], res.stderr
    assert "Traceback" not in res.output and _state(arch) == before


def test_gc_removes_chunks_no_snapshot_refers_to_whatever_their_age(tmp_path, inputs):
    """Chunks written by a session that never committed (a write killed, or whose clean-up failed)
    go at the next gc, even with --older-than-days far in the past."""
    import numpy as np
    import zarr

    (small, small_meta), _ = inputs
    arch = tmp_path / "arch"
    assert _ingest(arch, small, small_meta).exit_code == 0
    chunks = _chunks(arch)
    a = Archive.open(arch)
    session = a._repo.writable_session("main")
    root = zarr.open_group(session.store, mode="a")
    root.create_array("orphan", data=np.arange(4096, dtype="int64"), chunks=(1024,))
    del session, root
    assert len(_chunks(arch)) == len(chunks) + 4
    res = runner.invoke(app, ["gc", "--older-than-days", "365", "--archive", str(arch), "--json"])
    assert res.exit_code == 0, res.output
    assert _chunks(arch) == chunks
