"""Scientific camera files: an HDF5 frame dataset or a multi-page TIFF.

Cameras for the lab write their frames into one file instead of a video:
HDF5 (h5py) with a `(n, height, width)` dataset, or a TIFF with a page per
frame (tifffile). Both are probed without reading the frames: the HDF5
object tree and the TIFF page tags give the frame count, size and type, and
only `SAMPLE_FRAMES` frames (the first, the last, evenly between) are read,
to catch damage and to find the pixels' significant bits. A 2 GB file costs
the probe a few frames, not 2 GB.

Frame times come from the file when it has them (an HDF5 1-D dataset of one
time per frame whose name says time or stamp; a TIFF's ImageJ frame
interval), else from `camera.fps`.

Frames are read by range (`read`) as the video reader reads them: grey
uint8, cropped, one HDF5 read per run of consecutive frames (at most
`SLAB_BYTES` at a time, so only the chunks under the crop are read) or one
TIFF page per frame. 16-bit frames are scaled to 8 bits by the run's
significant bits (`to_grey8`), like a frame folder's.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import VideoError

HDF5_EXTS = (".h5", ".hdf5", ".hdf", ".he5")
TIFF_EXTS = (".tif", ".tiff")
#: frames the probe reads: damage in them is caught, and their brightest pixel sets the significant bits
SAMPLE_FRAMES = 8
#: the most bytes one HDF5 read of consecutive frames brings in
SLAB_BYTES = 16 * 2**20
_TIME_UNITS = {"s": 1.0, "sec": 1.0, "second": 1.0, "seconds": 1.0, "ms": 1e-3, "us": 1e-6, "\u00b5s": 1e-6,
               "ns": 1e-9}


def kind_of(path: Path) -> str | None:
    """"hdf5" or "tiff" for a camera file (by its name, or HDF5's signature), None for anything else."""
    suffix = path.suffix.lower()
    if suffix in TIFF_EXTS:
        return "tiff"
    if suffix in HDF5_EXTS:
        return "hdf5"
    import h5py

    try:
        return "hdf5" if h5py.is_hdf5(str(path)) else None
    except OSError:
        return None


def to_grey8(img: np.ndarray, depth_bits: int) -> np.ndarray:
    """A frame as grey uint8. 16-bit pixels are scaled by the run's significant bits
    (`VideoInfo.depth_bits`: 12 maps 0..4095 onto 0..255), rounded and saturated; 0 (unknown: a
    run ingested before the bits were stored) scales full 16-bit. Colour pages keep their luma."""
    import cv2

    if img.ndim == 3:
        img = cv2.cvtColor(np.ascontiguousarray(img[..., :3]), cv2.COLOR_RGB2GRAY)
    if img.dtype == np.uint8:
        return img
    scale = 255.0 / float(2 ** (max(8, int(depth_bits)) if depth_bits else 16) - 1)
    return cv2.convertScaleAbs(img, alpha=scale)


def depth_of(samples: list[np.ndarray]) -> int:
    """Significant bits of the sampled frames: 8 for 8-bit data, else the bit length of their brightest
    pixel (12 for 12-bit data in uint16; at least 8). The data's own range, so a 12-bit camera, or a 16-bit
    one exposed to a quarter of its range, fills the 8-bit working range."""
    if all(s.dtype == np.uint8 for s in samples):
        return 8
    return max(8, int(max(int(s.max()) for s in samples)).bit_length())


def sample_indices(n: int) -> np.ndarray:
    """The frames the probe reads: the first, the last and evenly between."""
    return np.unique(np.linspace(0, n - 1, min(n, SAMPLE_FRAMES)).round().astype(np.int64))


def check_pixels(name: str, dtype: np.dtype) -> None:
    if np.dtype(dtype) not in (np.uint8, np.uint16):
        raise VideoError(f"video: {name} holds {np.dtype(dtype)} pixels (expected 8- or 16-bit unsigned integers)")


def times_in_seconds(name: str, values: np.ndarray, units: str | None) -> np.ndarray:
    """Frame times from the file, in s from the first frame; refused unless finite and increasing."""
    factor = _TIME_UNITS.get((units or "s").strip().lower())
    if factor is None:
        raise VideoError(f"video: frame times {name} have units {units!r} (expected s, ms, us or ns)")
    t = np.asarray(values, dtype=np.float64) * factor
    if not np.all(np.isfinite(t)) or (t.size > 1 and np.any(np.diff(t) <= 0)):
        raise VideoError(f"video: frame times {name} are not finite and increasing")
    return t - t[0]


def frame_rate(t: np.ndarray, fps: float | None, src: str = "file") -> float:
    """The nominal frame rate: camera.fps for times made from it, else the median step of the file's."""
    if src == "metadata" and fps:
        return float(fps)
    if t.size > 1:
        return float(f"{1.0 / np.median(np.diff(t)):.9g}")  # 30, not 30.000000000000007 from ms times
    return float(fps) if fps else 1.0


def time_notes(name: str, t: np.ndarray, fps: float | None, src: str) -> list[str]:
    if src == "file" and fps is not None and t.size > 1 and abs(frame_rate(t, None) / float(fps) - 1.0) > 0.01:
        return [f"{name}'s frame times give {frame_rate(t, None):.4g} fps, camera.fps says {float(fps):g}: "
                "the file's times are used"]
    return []


def one_frame_note(name: str, n: int) -> list[str]:
    return [f"{name} holds a single frame: there is no run to measure"] if n == 1 else []


