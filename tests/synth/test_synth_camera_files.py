"""`synth --codec hdf5|tiff`: a scientific camera's file holding the rendered frames at 8, 12 or 16
bits (uint16 with a dither in the low bits), HDF5 with its frame times beside the frames."""

from __future__ import annotations

import json

import h5py
import numpy as np
import pytest
import tifffile
from typer.testing import CliRunner

from _synth_helpers import TINY
from heaparchive._cli.app import app
from heaparchive.errors import InputError
from heaparchive.synth import SceneParams, generate, iter_frames


def _rendered(**kw) -> np.ndarray:
    return np.stack([f for _, f in iter_frames(**TINY, **kw)])


@pytest.mark.parametrize("codec,bits", [("hdf5", 12), ("hdf5", 8), ("tiff", 16), ("tiff", 8)])
def test_camera_file_holds_the_rendered_frames(tmp_path, codec, bits):
    res = generate(tmp_path, codec=codec, bit_depth=bits, **TINY)
    assert res.video.suffix == (".h5" if codec == "hdf5" else ".tif")
    if codec == "hdf5":
        with h5py.File(res.video) as f:
            frames, t_ms = f["frames"][()], f["timestamps"][()]
            assert f["timestamps"].attrs["units"] == "ms" and f["frames"].attrs["bit_depth"] == bits
        np.testing.assert_allclose(t_ms / 1e3, np.arange(res.n_frames) / TINY["fps"])
    else:
        frames = tifffile.imread(res.video)
    assert frames.dtype == (np.uint8 if bits == 8 else np.uint16) and frames.shape[0] == res.n_frames
    grey = _rendered(codec=codec, bit_depth=bits)
    if bits == 8:
        np.testing.assert_array_equal(frames, grey)
    else:
        step = (2**bits - 1) / 255.0
        err = frames.astype(np.float64) - grey * step
        assert np.abs(err).max() <= 0.5 * step + 0.5  # the dither: within half a grey level
        assert frames.max() > 255 * step * 0.9 or grey.max() < 230  # the range is used
        assert len(np.unique(frames[0] % int(step))) > 4  # the low bits are not all zero


def test_hdf5_without_times_and_metadata_fps(tmp_path):
    res = generate(tmp_path, codec="hdf5", bit_depth=12, hdf5_times=False, **TINY)
    with h5py.File(res.video) as f:
        assert list(f) == ["frames"]
    assert json.loads(res.meta.read_text())["camera"]["fps"] == TINY["fps"]


@pytest.mark.parametrize("changes,match", [(dict(codec="mpeg4", bit_depth=12), "8 for codec 'mpeg4'"),
                                           (dict(codec="hdf5", bit_depth=10), "8, 12 or 16"),
                                           (dict(codec="tiff", video_ext="png"), "one of tif, tiff"),
                                           (dict(codec="hdf5", hdf5_times=1), "true or false")])
def test_bad_camera_file_parameters(changes, match):
    with pytest.raises(InputError, match=match):
        SceneParams(**changes)


def test_cli_writes_a_tiff(tmp_path):
    res = CliRunner().invoke(app, ["synth", str(tmp_path), "--codec", "tiff", "--bit-depth", "16", "--width", "320",
                                   "--height", "240", "--fps", "15", "--h", "0.5", "--duration", "1", "--t0", "0.5", "--json"])
    assert res.exit_code == 0, res.output
    path = json.loads(res.stdout)["paths"]["video"]
    with tifffile.TiffFile(path) as tif:
        assert len(tif.pages) == 15 and tif.pages[0].dtype == np.uint16
