"""Accuracy on scientific camera files (synth -> ingest -> process), against the synthetic truth,
within the accuracy matrix's targets (`heaparchive.study.accuracy.TARGETS`): HDF5 with 12-bit data in
uint16, with its frame times beside the frames or from camera.fps only, and multi-page TIFF at 8 and
16 bits. The frames go through the same pipeline as a video's (ROI crop, the coarse-to-fine passes)."""

from __future__ import annotations

import re

import pytest

from heaparchive.archive import layout
from heaparchive.archive.repo import Archive
from test_accuracy import check, run_scene

SMALL = dict(width_px=320, height_px=240)  # a 1-frame chunk per frame in HDF5: 140 MB at 16 bits
FAST = [
    ("hdf5-12bit-times", dict(mode="fixed", F_cm2_s=2.68, h_cm=1.5, codec="hdf5", bit_depth=12, seed=41, **SMALL),
     "file"),
    ("hdf5-12bit-camera-fps", dict(mode="variable", F_cm2_s=2.0, h0_cm=12.0, codec="hdf5", bit_depth=12,
                                   hdf5_times=False, polarity="dark", seed=42, **SMALL), "metadata"),
    ("tiff-8bit", dict(mode="fixed", F_cm2_s=1.2, h_cm=4.0, codec="tiff", bit_depth=8, polarity="dark", seed=43,
                       **SMALL), "metadata"),
    ("tiff-16bit", dict(mode="variable", F_cm2_s=1.5, h0_cm=18.0, codec="tiff", bit_depth=16, seed=44, **SMALL),
     "metadata"),
]
SLOW = [
    ("hdf5-12bit-640", dict(mode="fixed", F_cm2_s=2.0, h_cm=2.5, codec="hdf5", bit_depth=12, seed=45), "file"),
    ("tiff-16bit-640-dark", dict(mode="fixed", F_cm2_s=2.68, h_cm=1.5, codec="tiff", bit_depth=16, polarity="dark",
                                 seed=46), "metadata"),
]


def _check_camera_file(tmp_path_factory, name, params, times_from):
    found, truth = run_scene(tmp_path_factory, name, params)
    check(found, truth)
    [arch] = [p / "arch" for p in tmp_path_factory.getbasetemp().iterdir()
              if re.fullmatch(rf"{re.escape(name)}\d+", p.name)]  # run_scene's folder (not its "current" link)
    root = Archive.open(arch).read().root
    [rid] = layout.run_ids(root)
    video = dict(layout.run_group(root, rid).attrs["video"])
    assert video["kind"] == params["codec"] and video["fps_source"] == times_from
    assert video["depth_bits"] == params["bit_depth"]


@pytest.mark.parametrize("name,params,times_from", FAST, ids=[n for n, *_ in FAST])
def test_camera_file_accuracy(tmp_path_factory, name, params, times_from):
    _check_camera_file(tmp_path_factory, name, params, times_from)


@pytest.mark.slow
@pytest.mark.parametrize("name,params,times_from", SLOW, ids=[n for n, *_ in SLOW])
def test_camera_file_accuracy_full_size(tmp_path_factory, name, params, times_from):
    _check_camera_file(tmp_path_factory, name, params, times_from)
