"""stages.measure_vars: the `frame` coordinate of a measure just made, as the archive's reading would find it."""

from __future__ import annotations

import numpy as np
import zarr
from zarr.storage import MemoryStore

from heaparchive.archive import layout
from heaparchive.pipeline import stages


def test_the_frame_coordinate_is_the_one_read_back_from_the_video_times():
    tv = np.cumsum(np.random.default_rng(3).uniform(0.02, 0.05, 400))  # uneven, strictly increasing
    g = zarr.open_group(MemoryStore(), mode="w")
    g.create_group("video").create_array("t_video_s", data=tv)
    index = np.r_[np.arange(0, 400, 16), np.arange(100, 140)]  # a coarse pass, then a finer one
    m = {"t_video_s": tv[index], "_frame": index, "area": np.zeros(index.size), "_calibration": {}}
    mv = stages.measure_vars(m)
    without = {k: v for k, v in mv.items() if k != "frame"}
    read_back = layout.frame_coordinate(g, without)
    assert list(mv)[0] == "frame" and mv["frame"][0] == read_back["frame"][0]
    np.testing.assert_array_equal(mv["frame"][1], read_back["frame"][1])
    assert mv["frame"][2:] == read_back["frame"][2:]  # units, long name


def test_a_stored_frame_coordinate_is_kept():
    m = {"t_video_s": np.arange(3.0), "frame": np.array([4, 5, 6]), "_frame": np.array([0, 1, 2])}
    np.testing.assert_array_equal(stages.measure_vars(m)["frame"][1], [4, 5, 6])
