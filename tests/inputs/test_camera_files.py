"""Scientific camera files (HDF5 frame datasets, multi-page TIFF): probed without reading the
frames, read by range and crop as grey uint8 scaled by the data's significant bits."""

from __future__ import annotations

import os

import h5py
import numpy as np
import pytest
import tifffile

from heaparchive.errors import VideoError
from heaparchive.inputs.camera_files import SAMPLE_FRAMES
from heaparchive.inputs.video import probe, read_frames, read_spans

RNG = np.random.default_rng(5)
STACK12 = RNG.integers(0, 4096, (24, 30, 40)).astype(np.uint16)
STACK12[7, 0, 0] = 4095  # the brightest pixel, in a sampled frame (see SAMPLE_FRAMES)


def _h5(path, datasets: dict, attrs: dict | None = None):
    with h5py.File(path, "w") as f:
        for name, data in datasets.items():
            f.create_dataset(name, data=data, chunks=(1, *data.shape[1:]) if data.ndim == 3 else None)
        for (name, key), v in (attrs or {}).items():
            f[name].attrs[key] = v
    return path


def _8bit(stack):
    return np.round(stack.astype(np.float64) * (255.0 / 4095.0))


def test_hdf5_12_bit_frames_and_their_times(tmp_path):
    t_ms = np.arange(24) * 40.0 + 1000.0  # 25 fps, the clock starting at 1 s
    p = _h5(tmp_path / "cam.h5", {"entry/frames": STACK12, "entry/frame_timestamps": t_ms},
            {("entry/frame_timestamps", "units"): "ms"})
    info = probe(p, fps=30.0)  # the file's own times win over camera.fps, with a note
    assert (info.kind, info.n_frames, info.width, info.height, info.depth_bits) == ("hdf5", 24, 40, 30, 12)
    assert info.dataset == "/entry/frames" and info.to_attrs()["dataset"] == "/entry/frames"
    assert info.fps == 25.0 and info.fps_source == "file"
    np.testing.assert_allclose(info.t_video_s, np.arange(24) * 0.04)
    assert any("camera.fps says 30" in n for n in info.notes)
    got = dict(read_frames(p, info, 2, 20, step=3, crop=(5, 25, 10, 35)))
    assert sorted(got) == list(range(2, 20, 3))
    for i, f in got.items():
        assert f.dtype == np.uint8 and f.shape == (20, 25)
        np.testing.assert_allclose(f, _8bit(STACK12[i, 5:25, 10:35]), atol=0.51)


def test_hdf5_without_times_takes_camera_fps_and_needs_it(tmp_path):
    p = _h5(tmp_path / "cam.h5", {"frames": STACK12})
    info = probe(p, fps=50.0)
    assert info.fps == 50.0 and info.fps_source == "metadata" and info.t_video_s[-1] == pytest.approx(23 / 50)
    with pytest.raises(VideoError, match="camera.fps is required for cam.h5"):
        probe(p)


def test_hdf5_dataset_named_or_found(tmp_path):
    p = _h5(tmp_path / "two.h5", {"a/frames": STACK12, "b/dark": STACK12[:3]})
    with pytest.raises(VideoError, match=r"2 3-D datasets \(/a/frames, /b/dark\): name the frames with --dataset"):
        probe(p, fps=30.0)
    assert probe(p, fps=30.0, dataset="b/dark").n_frames == 3
    assert probe(p, fps=30.0, dataset="/a/frames").dataset == "/a/frames"
    with pytest.raises(VideoError, match="has no dataset 'c'"):
        probe(p, fps=30.0, dataset="c")
    with pytest.raises(VideoError, match="it is a group"):
        probe(p, fps=30.0, dataset="a")
    flat = _h5(tmp_path / "flat.h5", {"img": STACK12[0]})
    with pytest.raises(VideoError, match="no 3-D"):
        probe(flat, fps=30.0)
    with pytest.raises(VideoError, match=r"shape \(30, 40\)"):
        probe(flat, fps=30.0, dataset="img")


def test_dataset_for_a_video_is_refused(tmp_path):
    (tmp_path / "v.mp4").write_bytes(b"x" * 100)
    with pytest.raises(VideoError, match="--dataset names a dataset of an HDF5 file; v.mp4 is not one"):
        probe(tmp_path / "v.mp4", dataset="frames")


@pytest.mark.parametrize("data,match", [(STACK12.astype(np.float32), "float32 pixels"),
                                        (STACK12.astype(np.int16), "int16 pixels")])
def test_hdf5_pixels_other_than_unsigned_8_or_16_bit(tmp_path, data, match):
    with pytest.raises(VideoError, match=match):
        probe(_h5(tmp_path / "f.h5", {"frames": data}), fps=30.0)


def test_hdf5_bad_times(tmp_path):
    back = np.arange(24, dtype=float)[::-1]
    with pytest.raises(VideoError, match="not finite and increasing"):
        probe(_h5(tmp_path / "b.h5", {"frames": STACK12, "time": back}), fps=30.0)
    with pytest.raises(VideoError, match="units 'fortnights'"):
        probe(_h5(tmp_path / "u.h5", {"frames": STACK12, "time": np.arange(24.0)}, {("time", "units"): "fortnights"}))


def test_hdf5_truncated_or_unwritten(tmp_path):
    p = _h5(tmp_path / "full.h5", {"frames": STACK12})
    data = p.read_bytes()
    (tmp_path / "cut.h5").write_bytes(data[: len(data) // 2])
    with pytest.raises(VideoError, match="cut.h5 is not a readable HDF5 file .*truncated"):
        probe(tmp_path / "cut.h5", fps=30.0)
    with h5py.File(tmp_path / "part.h5", "w") as f:  # a recording cut short: frames 10.. never written
        ds = f.create_dataset("frames", (24, 30, 40), np.uint16, chunks=(1, 30, 40))
        ds[:10] = STACK12[:10]
    with pytest.raises(VideoError, match="incomplete \\(10 of 24 chunks of /frames written\\)"):
        probe(tmp_path / "part.h5", fps=30.0)
    (tmp_path / "junk.h5").write_bytes(b"not hdf5" * 100)
    with pytest.raises(VideoError, match="junk.h5 is not a readable HDF5 file"):
        probe(tmp_path / "junk.h5", fps=30.0)


def _read_bytes_of_this_process() -> int:
    with open("/proc/self/io") as fh:
        return int(next(ln for ln in fh if ln.startswith("rchar:")).split()[1])


def _sparse_2_gb(path, kind: str, n: int, h: int, w: int) -> None:
    """A 2 GB frame file whose frames are allocated but (but for the first) never written: sparse on disk."""
    if kind == "hdf5":
        with h5py.File(path, "w") as f:
            dcpl = h5py.h5p.create(h5py.h5p.DATASET_CREATE)
            dcpl.set_alloc_time(h5py.h5d.ALLOC_TIME_EARLY)
            dcpl.set_fill_time(h5py.h5d.FILL_TIME_NEVER)
            h5py.h5d.create(f.id, b"frames", h5py.h5t.STD_U16LE, h5py.h5s.create_simple((n, h, w)), dcpl=dcpl)
            f["frames"][0] = 4095
    else:
        m = tifffile.memmap(path, shape=(n, h, w), dtype=np.uint16, photometric="minisblack")
        m[0] = 4095
        m.flush()
        del m


@pytest.mark.skipif(not os.path.exists("/proc/self/io"), reason="needs Linux's per-process read counter")
@pytest.mark.parametrize("kind", ["hdf5", "tiff"])
def test_probing_a_2_gb_file_reads_a_few_frames_only(tmp_path, kind):
    """A 2 GB file of 1000 frames is probed reading its object tree or page tags and SAMPLE_FRAMES
    frames of 2 MB, not its 2 GB."""
    n, h, w = 1000, 1024, 1024
    path = tmp_path / ("big.h5" if kind == "hdf5" else "big.tif")
    _sparse_2_gb(path, kind, n, h, w)
    assert path.stat().st_size > 2e9
    before = _read_bytes_of_this_process()
    info = probe(path, fps=100.0)
    read = _read_bytes_of_this_process() - before
    assert info.n_frames == n and info.depth_bits == 12
    assert read < (SAMPLE_FRAMES + 8) * h * w * 2, read  # the sampled frames and a little more: under 2 %


@pytest.mark.parametrize("bits", [8, 16])
def test_multi_page_tiff_frames(tmp_path, bits):
    stack = (STACK12 >> 4).astype(np.uint8) if bits == 8 else (STACK12.astype(np.uint32) * 16).astype(np.uint16)
    p = tmp_path / "cam.tif"
    with tifffile.TiffWriter(p) as tw:
        for frame in stack:
            tw.write(frame, photometric="minisblack", contiguous=False, metadata=None)
    info = probe(p, fps=30.0)
    assert (info.kind, info.n_frames, info.width, info.height, info.fps_source) == ("tiff", 24, 40, 30, "metadata")
    assert info.depth_bits == bits
    got = dict(read_spans(p, info, [np.arange(0, 3), np.arange(20, 24)], crop=(0, 30, 5, 40)))
    assert sorted(got) == [0, 1, 2, 20, 21, 22, 23]
    for i, f in got.items():
        want = stack[i, :, 5:] if bits == 8 else stack[i, :, 5:].astype(float) * (255.0 / 65535.0)
        np.testing.assert_allclose(f, want, atol=0.51)
    with pytest.raises(VideoError, match="camera.fps is required for cam.tif"):
        probe(p)


def test_imagej_tiff_frame_interval(tmp_path):
    p = tmp_path / "ij.tif"
    tifffile.imwrite(p, STACK12, imagej=True, metadata={"axes": "TYX", "finterval": 0.01})
    info = probe(p)
    assert info.n_frames == 24 and info.fps == 100.0 and info.fps_source == "file"


def test_tiff_truncated_or_mixed(tmp_path):
    p = tmp_path / "full.tif"
    with tifffile.TiffWriter(p) as tw:
        for frame in STACK12:
            tw.write(frame, photometric="minisblack", contiguous=False, metadata=None)
    data = p.read_bytes()
    for cut in (len(data) // 2, len(data) - 10):
        (tmp_path / "cut.tif").write_bytes(data[:cut])
        with pytest.raises(VideoError, match="cut.tif is (truncated|damaged or truncated)"):
            probe(tmp_path / "cut.tif", fps=30.0)
    with tifffile.TiffWriter(tmp_path / "mixed.tif") as tw:
        tw.write(STACK12[0], photometric="minisblack", contiguous=False, metadata=None)
        tw.write(STACK12[1, :20], photometric="minisblack", contiguous=False, metadata=None)
    with pytest.raises(VideoError, match="mixes page sizes"):
        probe(tmp_path / "mixed.tif", fps=30.0)
    (tmp_path / "junk.tif").write_bytes(b"not a tiff" * 100)
    with pytest.raises(VideoError, match="junk.tif is not a readable TIFF"):
        probe(tmp_path / "junk.tif", fps=30.0)


def test_rgb_tiff_pages_are_read_as_their_luma(tmp_path):
    import cv2

    rgb = RNG.integers(0, 256, (4, 30, 40, 3)).astype(np.uint8)
    p = tmp_path / "rgb.tif"
    tifffile.imwrite(p, rgb, photometric="rgb")
    info = probe(p, fps=30.0)
    assert (info.n_frames, info.width, info.height, info.depth_bits) == (4, 40, 30, 8)
    for i, f in read_frames(p, info):
        np.testing.assert_array_equal(f, cv2.cvtColor(rgb[i], cv2.COLOR_RGB2GRAY))
