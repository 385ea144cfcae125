"""HDF5 frame files (h5py): a `(n, height, width)` dataset, probed by its object tree, read by slabs.

The frame dataset is the one `--dataset` names, else the file's only 3-D
dataset. Frame times come from a 1-D dataset of n numbers whose name says
time or stamp (units from its `units` attribute: s, ms, us, ns; seconds
without one), else from `camera.fps`. See `camera_files` for what the probe
reads and how the pixels reach 8 bits.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Iterator

import numpy as np

from ..errors import VideoError
from .camera_files import (SLAB_BYTES, check_pixels, depth_of, frame_rate, one_frame_note, sample_indices,
                           time_notes, times_in_seconds, to_grey8)
from .video import _short


def _open(path: Path):
    import h5py

    try:
        return h5py.File(str(path), "r")
    except Exception as e:  # OSError for a truncated file ("truncated file: eof = ...") or not HDF5 at all
        raise VideoError(f"video: {path.name} is not a readable HDF5 file ({_short(e)})") from None


def _datasets(f) -> list:
    """Every dataset of the file (external links and broken objects left out)."""
    import h5py

    found: list = []

    def visit(_name, obj) -> None:
        if isinstance(obj, h5py.Dataset):
            found.append(obj)

    f.visititems(visit)
    return found


def frame_dataset(f, name: str, dataset: str | None):
    """The frame dataset: the one named, else the only 3-D one; one line saying why when there is none."""
    import h5py

    if dataset is not None:
        obj = f.get(dataset)
        if not isinstance(obj, h5py.Dataset):
            raise VideoError(f"video: {name} has no dataset {dataset!r}"
                             + (" (it is a group)" if obj is not None else ""))
        if obj.ndim != 3:
            raise VideoError(f"video: dataset {obj.name} of {name} has shape {obj.shape} "
                             "(expected (n, height, width) frames)")
        return obj
    cubes = [d for d in _datasets(f) if d.ndim == 3]
    if not cubes:
        raise VideoError(f"video: {name} holds no 3-D (n, height, width) dataset of frames")
    if len(cubes) > 1:
        raise VideoError(f"video: {name} holds {len(cubes)} 3-D datasets ({', '.join(d.name for d in cubes)}): "
                         "name the frames with --dataset")
    return cubes[0]


def _times(f, frames, name: str, fps: float | None) -> tuple[np.ndarray, str, list[str]]:
    """Frame times (s from the first frame), where they came from ("file"/"metadata"), notes."""
    n = frames.shape[0]
    timely = [d for d in _datasets(f) if d.ndim == 1 and d.shape[0] == n and d.dtype.kind in "uif"
              and any(w in d.name.rsplit("/", 1)[-1].lower() for w in ("time", "stamp"))]
    if len(timely) > 1:  # prefer those beside the frames
        near = [d for d in timely if d.parent.name == frames.parent.name]
        timely = near if near else timely
    if len(timely) == 1:
        d = timely[0]
        units = d.attrs.get("units", d.attrs.get("unit"))
        units = units.decode() if isinstance(units, bytes) else (None if units is None else str(units))
        return times_in_seconds(f"{d.name} of {name}", d[()], units), "file", []
    notes = []
    if timely:
        if fps is None:
            raise VideoError(f"video: {name} has {len(timely)} frame-time datasets "
                             f"({', '.join(d.name for d in timely)}); give camera.fps in the metadata")
        notes.append(f"{name} has several frame-time datasets ({', '.join(d.name for d in timely)}): "
                     "camera.fps is used")
    if fps is None:
        raise VideoError(f"metadata: camera.fps is required for {name} (no frame-time dataset beside {frames.name})")
    return np.arange(n) / float(fps), "metadata", notes


def _check_written(frames, name: str) -> None:
    """A chunked dataset whose chunks were not all written (a recording cut short) is refused."""
    if frames.chunks is None:
        return
    expected = math.prod(-(-s // c) for s, c in zip(frames.shape, frames.chunks))
    stored = frames.id.get_num_chunks()
    if stored < expected:
        raise VideoError(f"video: {name} is incomplete ({stored} of {expected} chunks of {frames.name} written)")


def probe_hdf5(path: Path, fps: float | None, dataset: str | None = None):
    """The frame dataset's shape and type, its frame times, and the sampled frames (never all of them)."""
    from .video import VideoInfo

    with _open(path) as f:
        frames = frame_dataset(f, path.name, dataset)
        check_pixels(f"dataset {frames.name} of {path.name}", frames.dtype)
        n, height, width = (int(s) for s in frames.shape)
        if n == 0 or height == 0 or width == 0:
            raise VideoError(f"video: dataset {frames.name} of {path.name} holds no frames (shape {frames.shape})")
        _check_written(frames, path.name)
        try:
            samples = [frames[int(i)] for i in sample_indices(n)]
        except Exception as e:  # a damaged chunk, a missing filter plugin
            raise VideoError(f"video: frames of {path.name} do not read ({_short(e)})") from None
        t, src, notes = _times(f, frames, path.name, fps)
        name = frames.name
    notes += time_notes(path.name, t, fps, src) + one_frame_note(path.name, n)
    idx = np.arange(n, dtype=np.int64)
    return VideoInfo("hdf5", n, width, height, frame_rate(t, fps, src), src, "hdf5", t, idx, np.ones(n, bool),
                     tuple(notes), depth_bits=depth_of(samples), dataset=name)


def _runs(wanted: np.ndarray, per_read: int) -> Iterator[tuple[int, int]]:
    """[a, b) ranges of consecutive wanted frames, each at most `per_read` long."""
    cuts = np.flatnonzero(np.diff(wanted) != 1) + 1
    for run in np.split(wanted, cuts):
        for k in range(0, run.size, per_read):
            part = run[k:k + per_read]
            yield int(part[0]), int(part[-1]) + 1


def read_hdf5(path: Path, dataset: str, depth_bits: int, wanted: np.ndarray, box: tuple[int, int, int, int]
              ) -> Iterator[tuple[int, np.ndarray]]:
    """(index, grey uint8 frame) of the wanted frames, cropped to `box`: one read per run of consecutive
    frames (HDF5 reads only the chunks under the crop)."""
    r0, r1, c0, c1 = box
    with _open(path) as f:
        frames = f[dataset]
        per_read = max(1, SLAB_BYTES // max(1, (r1 - r0) * (c1 - c0) * frames.dtype.itemsize))
        for a, b in _runs(np.asarray(wanted, np.int64), per_read):
            try:
                slab = frames[a:b, r0:r1, c0:c1]
            except Exception as e:
                raise VideoError(f"video: frames {a}..{b - 1} of {path.name} do not read ({_short(e)})") from None
            for k in range(b - a):
                yield a + k, to_grey8(slab[k], depth_bits)
