"""Multi-page TIFF (tifffile): a page per frame, probed by its tags, read page by page.

See `camera_files` for what the probe reads and how the pixels reach 8 bits.
"""

from __future__ import annotations

import logging
from contextlib import contextmanager
from pathlib import Path
from typing import Iterator

import numpy as np

from ..errors import VideoError
from .camera_files import (check_pixels, depth_of, frame_rate, one_frame_note, sample_indices, time_notes,
                           to_grey8)
from .video import _short


@contextmanager
def _tiff(path: Path):
    """The open TiffFile; what tifffile logs as damage (a broken page chain) is raised as a VideoError."""
    import tifffile

    problems: list[str] = []

    class _Catch(logging.Handler):
        def emit(self, record: logging.LogRecord) -> None:
            if record.levelno >= logging.WARNING:
                problems.append(record.getMessage())

    log = logging.getLogger("tifffile")
    catch = _Catch()
    log.addHandler(catch)
    try:
        try:
            tif = tifffile.TiffFile(str(path))
        except Exception as e:
            raise VideoError(f"video: {path.name} is not a readable TIFF ({_short(e)})") from None
        with tif:
            yield tif, problems
    finally:
        log.removeHandler(catch)


def probe_tiff(path: Path, fps: float | None):
    """Pages (tags only), their data's extent within the file, and the sampled frames."""
    from .video import VideoInfo

    size = path.stat().st_size
    with _tiff(path) as (tif, problems):
        try:
            pages = list(tif.pages)
            first = pages[0]
            for k, page in enumerate(pages):
                if page.shape != first.shape or page.dtype != first.dtype:
                    raise VideoError(f"video: {path.name} mixes page sizes or types (page {k} is "
                                     f"{page.shape} {page.dtype}, page 0 {first.shape} {first.dtype})")
                if any(o + c > size for o, c in zip(page.dataoffsets, page.databytecounts)):
                    raise VideoError(f"video: {path.name} is truncated (page {k} of {len(pages)} ends past the file)")
            if problems:
                raise VideoError(f"video: {path.name} is damaged or truncated ({problems[0][:160]})")
            check_pixels(path.name, first.dtype)
            if len(first.shape) not in (2, 3) or (len(first.shape) == 3 and first.shape[2] not in (3, 4)):
                raise VideoError(f"video: {path.name} has pages of shape {first.shape} (expected grey or RGB frames)")
            samples = [pages[i].asarray() for i in sample_indices(len(pages))]
            interval = (tif.imagej_metadata or {}).get("finterval") if tif.is_imagej else None
        except VideoError:
            raise
        except Exception as e:
            raise VideoError(f"video: {path.name} is damaged or truncated ({_short(e)})") from None
    n = len(pages)
    if interval:
        t, src = np.arange(n) * float(interval), "file"
    elif fps is not None:
        t, src = np.arange(n) / float(fps), "metadata"
    else:
        raise VideoError(f"metadata: camera.fps is required for {path.name} (the TIFF holds no frame times)")
    notes = time_notes(path.name, t, fps, src) + one_frame_note(path.name, n)
    idx = np.arange(n, dtype=np.int64)
    return VideoInfo("tiff", n, int(first.shape[1]), int(first.shape[0]), frame_rate(t, fps, src), src, "tiff",
                     t, idx, np.ones(n, bool), tuple(notes), depth_bits=depth_of(samples))


def read_tiff(path: Path, depth_bits: int, wanted: np.ndarray, box: tuple[int, int, int, int]
              ) -> Iterator[tuple[int, np.ndarray]]:
    """(index, grey uint8 frame) of the wanted pages, cropped to `box`."""
    r0, r1, c0, c1 = box
    with _tiff(path) as (tif, _):
        pages = tif.pages
        for i in (int(k) for k in wanted):
            try:
                img = pages[i].asarray()
            except Exception as e:
                raise VideoError(f"video: page {i} of {path.name} does not read ({_short(e)})") from None
            yield i, np.ascontiguousarray(to_grey8(img[r0:r1, c0:c1], depth_bits))
