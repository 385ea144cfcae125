"""`ingest` of scientific camera files: HDF5 frame datasets and multi-page TIFF kept bit-exact and
hashed; a damaged file, an ambiguous HDF5 or a wrong --dataset is one line, exit 1, archive unchanged."""

from __future__ import annotations

import hashlib
import json

import h5py
import numpy as np
import pytest
import tifffile
from typer.testing import CliRunner

from heaparchive._cli.app import app
from heaparchive.archive import layout
from heaparchive.archive.repo import Archive
from helpers import write_meta
from test_ingest_refusals import _refused  # one line, exit 1, the archive as it was

runner = CliRunner()
FRAMES = np.random.default_rng(2).integers(0, 4096, (20, 120, 160)).astype(np.uint16)


def _h5(path, **datasets):
    with h5py.File(path, "w") as f:
        for name, data in datasets.items():
            f.create_dataset(name, data=data, chunks=(1, *data.shape[1:]) if data.ndim == 3 else None)
    return path


def _tiff(path, frames):
    with tifffile.TiffWriter(path) as tw:
        for frame in frames:
            tw.write(frame, photometric="minisblack", contiguous=False, metadata=None)
    return path


def _ingest(arch, *args):
    return runner.invoke(app, ["ingest", *map(str, args), "--archive", str(arch), "--json"])


@pytest.fixture
def arch(tmp_path):
    """An archive holding one HDF5 run (12-bit frames, their times beside them)."""
    p = _h5(tmp_path / "first.h5", frames=FRAMES, timestamps=np.arange(20) / 25.0)
    a = tmp_path / "arch"
    res = _ingest(a, p, "--meta", write_meta(tmp_path / "first.json", run_id="h5-run"))
    assert res.exit_code == 0, res.output
    return a


def test_hdf5_run_stored_bit_exact(arch, tmp_path):
    g = layout.run_group(Archive.open(arch).read().root, "h5-run")
    data = (tmp_path / "first.h5").read_bytes()
    assert b"".join(layout.read_bytes(g["raw/video"])) == data
    ing, video = dict(g.attrs["ingest"]), dict(g.attrs["video"])
    assert ing["video_sha256"] == hashlib.sha256(data).hexdigest() and ing["video_kind"] == "file"
    assert (video["kind"], video["n_frames"], video["dataset"], video["depth_bits"]) == ("hdf5", 20, "/frames", 12)
    assert (video["fps"], video["fps_source"]) == (25.0, "file")
    info = layout.video_info(g)
    assert info.dataset == "/frames" and info.depth_bits == 12


def test_multi_page_tiff_is_every_page(arch, tmp_path):
    p = _tiff(tmp_path / "stack.tif", (FRAMES >> 4).astype(np.uint8))
    res = _ingest(arch, p, "--meta", write_meta(tmp_path / "t.json", run_id="tif-run", camera__fps=30))
    assert res.exit_code == 0, res.output
    assert json.loads(res.stdout)["n_frames"] == 20  # not a 1-frame video
    g = layout.run_group(Archive.open(arch).read().root, "tif-run")
    assert b"".join(layout.read_bytes(g["raw/video"])) == p.read_bytes()
    assert dict(g.attrs["video"])["kind"] == "tiff"


def test_two_3d_datasets_need_dataset(arch, tmp_path):
    p = _h5(tmp_path / "two.h5", frames=FRAMES, dark=FRAMES[:4])
    meta = write_meta(tmp_path / "two.json", run_id="two-run", camera__fps=30)
    _refused(arch, [p, "--meta", meta], "two.h5 holds 2 3-D datasets (/dark, /frames): name the frames with --dataset")
    _refused(arch, [p, "--meta", meta, "--dataset", "flat"], "two.h5 has no dataset 'flat'")
    res = _ingest(arch, p, "--meta", meta, "--dataset", "frames")
    assert res.exit_code == 0, res.output
    g = layout.run_group(Archive.open(arch).read().root, "two-run")
    assert dict(g.attrs["video"])["dataset"] == "/frames"
    again = _ingest(arch, p, "--meta", meta, "--dataset", "dark")  # the same file: the same run
    out = json.loads(again.stdout)
    assert out["status"] == "exists" and any("dataset /frames; dark was not stored" in w for w in out["warnings"])


@pytest.mark.parametrize("kind", ["h5", "tif"])
def test_truncated_camera_file(arch, tmp_path, kind):
    full = (_h5(tmp_path / "full.h5", frames=FRAMES) if kind == "h5"
            else _tiff(tmp_path / "full.tif", FRAMES))
    data = full.read_bytes()
    cut = tmp_path / f"cut.{kind}"
    cut.write_bytes(data[: len(data) * 2 // 3])
    meta = write_meta(tmp_path / "c.json", run_id="cut-run", camera__fps=30)
    line = _refused(arch, [cut, "--meta", meta], f"cut.{kind}")
    assert "truncated" in line


def test_dataset_is_for_hdf5_only(arch, tmp_path):
    p = _tiff(tmp_path / "s.tif", FRAMES)
    _refused(arch, [p, "--meta", write_meta(tmp_path / "s.json", camera__fps=30), "--dataset", "frames"],
             "--dataset names a dataset of an HDF5 file; s.tif is not one")
    res = runner.invoke(app, ["ingest", str(tmp_path), "--dataset", "frames", "--archive", str(arch)])
    assert res.exit_code == 2 and "--dataset names the frames of one HDF5 file" in res.stderr
