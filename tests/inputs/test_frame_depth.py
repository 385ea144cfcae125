"""16-bit frame folders (scientific and high-speed cameras write 12-bit data in
16-bit TIFF): scaled to 8 bits by the folder's significant bits, not by OpenCV's
fixed 1/256, which would leave 12-bit data 16 grey levels."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from heaparchive.inputs.video import probe, read_frames


def _folder(tmp_path, frames, ext):
    d = tmp_path / "frames"
    d.mkdir()
    for i, f in enumerate(frames):
        assert cv2.imwrite(str(d / f"frame_{i:03d}{ext}"), f)
    return d


@pytest.mark.parametrize("ext", [".tif", ".png"])
def test_12_bit_data_in_16_bit_frames_fills_the_8_bit_range(tmp_path, ext):
    rng = np.random.default_rng(1)
    frames = [rng.integers(0, 4096, (30, 40)).astype(np.uint16) for _ in range(3)]
    frames[1][0, 0] = 4095  # the brightest pixel of the folder sets the depth
    info = probe(_folder(tmp_path, frames, ext), fps=30.0)
    assert info.depth_bits == 12 and info.to_attrs()["depth_bits"] == 12
    got = dict(read_frames(tmp_path / "frames", info))
    for i, f in enumerate(frames):
        assert got[i].dtype == np.uint8
        np.testing.assert_allclose(got[i], f * (255.0 / 4095.0), atol=0.51)  # rounded, one scale for all frames
    assert got[1].max() == 255


def test_8_bit_frames_are_read_as_they_are(tmp_path):
    frames = [np.full((30, 40), 10 * i, np.uint8) for i in range(3)]
    info = probe(_folder(tmp_path, frames, ".png"), fps=30.0)
    assert info.depth_bits == 8
    for i, f in read_frames(tmp_path / "frames", info):
        np.testing.assert_array_equal(f, frames[i])


def test_a_run_ingested_before_the_bits_were_stored_reads_16_bit_frames_as_before(tmp_path):
    from dataclasses import replace

    frames = [np.full((30, 40), 4095 * (i + 1), np.uint16) for i in range(3)]
    info = replace(probe(_folder(tmp_path, frames, ".tif"), fps=30.0), depth_bits=0)  # as `video_info` gives it
    for i, f in read_frames(tmp_path / "frames", info):
        np.testing.assert_allclose(f, frames[i] * (255.0 / 65535.0), atol=0.51)
