"""Writing a scene to disk: the video (PyAV), a PNG frame folder (OpenCV), a
scientific camera's file (HDF5 with h5py, multi-page TIFF with tifffile), the
JSON and CSV side files, all under temporary names until `commit()`.

PyAV is used for every container because it controls what matters for a test
oracle: exact frame rate (a rational time base), constant quantiser (realistic
but bounded codec artefacts), single-threaded deterministic encoding, and the
pixel range (MPEG-4 part 2 stores limited-range luma, so grey levels are
mapped to 16..235 before encoding and decode back to the rendered values).
"""

from __future__ import annotations

import csv
import io
import os
import shutil
import uuid
from fractions import Fraction
from pathlib import Path
from typing import Any

import numpy as np

from heaparchive._json import clean, dumps

__all__ = ["VideoSink", "PngFolderSink", "CameraFileSink", "open_sink", "StagedFiles", "json_bytes", "csv_bytes"]

_CODECS = {
    # codec -> (PyAV codec, pix_fmt, container format by extension)
    "mpeg4": ("mpeg4", "yuv420p"),
    "mjpeg": ("mjpeg", "yuvj420p"),
    "ffv1": ("ffv1", "gray"),
    "h264": ("libx264", "yuv420p"),  # what most cameras write: B-frames, seek points ~2 s apart
}
#: colour scenes: codec -> pix_fmt (4:2:0 where the codec is usually so used, 4:4:4 lossless FFV1)
_COLOUR_PIX = {"mpeg4": "yuv420p", "mjpeg": "yuvj420p", "ffv1": "yuv444p", "h264": "yuv420p"}
_FORMATS = {"mp4": "mp4", "avi": "avi", "mkv": "matroska"}
_TV_RANGE = np.round(16.0 + np.arange(256) * (219.0 / 255.0)).astype(np.uint8)


def fps_fraction(fps: float) -> Fraction:
    """The frame rate as a small rational (29.97 -> 2997/100, 30 -> 30)."""
    return Fraction(fps).limit_denominator(1001)


#: x264's `cpu-independent`: without it x264's output follows the SIMD code the CPU offers (the same
#: frames encoded with its assembly off, `asm=0`, come out other pictures), so one seed gave other
#: H.264 pictures from one generation to the next as the sandbox moved between hosts. With it the
#: pictures are those of x264's plain C code (tests/synth/test_synth_video.py).
X264_PARAMS = "cpu-independent=1"


class VideoSink:
    """Encodes grey uint8 frames (or RGB ones, `colour`) into one video file with PyAV."""

    def __init__(self, path: Path, codec: str, ext: str, fps: float, width: int, height: int, *,
                 qscale: int, colour: bool = False) -> None:
        import av  # local: keep `import heaparchive.synth` light

        self.path = Path(path)
        self._av = av
        name, pix = _CODECS[codec]
        if colour:
            pix = _COLOUR_PIX[codec]
        self.colour = colour
        self.pix = pix
        self.c = av.open(str(self.path), "w", format=_FORMATS[ext])
        rate = fps_fraction(fps)
        s = self.c.add_stream(name, rate=rate)
        s.width, s.height, s.pix_fmt = width, height, pix
        cc = s.codec_context
        cc.thread_count = 1
        cc.time_base = 1 / rate
        if codec in ("mpeg4", "mjpeg"):
            cc.qscale = int(qscale)  # constant quantiser (sets the QSCALE flag)
            cc.qmin = cc.qmax = int(qscale)
        if codec == "mpeg4":
            cc.gop_size = max(1, int(round(float(rate))))  # a keyframe every ~second
            cc.max_b_frames = 0
        if codec == "h264":
            # constant quality from qscale (1..31 -> CRF 12..42, 5 -> 23, x264's default), 3 B-frames,
            # a seek point every ~2 s, one thread, and the same pictures on every CPU (X264_PARAMS)
            cc.gop_size = max(1, int(round(2.0 * float(rate))))
            cc.max_b_frames = 3
            cc.options = {"crf": str(int(qscale) + 18), "preset": "veryfast", "threads": "1", "bframes": "3",
                          "sc_threshold": "0", "x264-params": X264_PARAMS}
        self.s = s
        self.h, self.w = height, width
        self.n = 0
        if pix != "gray" and not colour:
            self._buf = np.full((height * 3 // 2, width), 128, dtype=np.uint8)

    def write(self, img: np.ndarray) -> None:
        if self.colour:
            frame = self._colour_frame(img)
        elif self.pix == "gray":
            frame = self._av.VideoFrame.from_ndarray(img, format="gray")
        else:
            y = _TV_RANGE[img] if self.pix == "yuv420p" else img  # MPEG-4 and H.264: limited range
            self._buf[: self.h] = y
            frame = self._av.VideoFrame.from_ndarray(self._buf, format=self.pix)
        frame.pts = self.n
        for pkt in self.s.encode(frame):
            self.c.mux(pkt)
        self.n += 1

    def _colour_frame(self, rgb: np.ndarray):
        """An RGB picture as a frame of the sink's YCbCr format (`synth.colour.ycbcr_planes`)."""
        from heaparchive.synth.colour import ycbcr_planes

        planes = ycbcr_planes(rgb, full_range=self.pix == "yuvj420p", subsample=self.pix != "yuv444p")
        frame = self._av.VideoFrame(self.w, self.h, self.pix)
        for plane, data in zip(frame.planes, planes):
            buf = np.frombuffer(plane, np.uint8).reshape(plane.height, plane.line_size)
            buf[:, : data.shape[1]] = data
        return frame

    def close(self) -> None:
        for pkt in self.s.encode():
            self.c.mux(pkt)
        self.c.close()

    def abort(self) -> None:
        try:
            self.c.close()
        except Exception:  # pragma: no cover - best effort on an error path
            pass


class PngFolderSink:
    """Writes frame_000000.png, frame_000001.png, ... into a folder."""

    def __init__(self, folder: Path) -> None:
        import cv2

        self._cv2 = cv2
        self.path = Path(folder)
        self.path.mkdir(parents=True, exist_ok=False)
        self.n = 0

    def write(self, img: np.ndarray) -> None:
        name = self.path / f"frame_{self.n:06d}.png"
        if img.ndim == 3:  # RGB (a colour scene): OpenCV writes BGR
            img = np.ascontiguousarray(img[..., ::-1])
        if not self._cv2.imwrite(str(name), img, [self._cv2.IMWRITE_PNG_COMPRESSION, 1]):
            raise OSError(f"could not write {name}")
        self.n += 1

    def close(self) -> None:
        pass

    def abort(self) -> None:
        shutil.rmtree(self.path, ignore_errors=True)


class CameraFileSink:
    """Writes the frames into one scientific camera file: an HDF5 dataset /frames of (n, height, width)
    (one chunk per frame; with `times_s`, their times in ms as /timestamps beside it), or a TIFF with a
    page per frame. With `bit_depth` 12 or 16 the pixels are uint16: grey level g becomes
    g (2^bits - 1) / 255 plus a dither of +-half a grey level from `rng`, so the low bits carry noise as
    a camera's do, and the frames read back at 8 bits are the rendered ones (to within rounding)."""

    def __init__(self, path: Path, codec: str, n_frames: int, width: int, height: int, *, bit_depth: int = 8,
                 times_s: np.ndarray | None = None, rng: np.random.Generator | None = None) -> None:
        self.path = Path(path)
        self.codec, self.bit_depth = codec, int(bit_depth)
        self._rng = rng if rng is not None else np.random.default_rng(0)
        self.n = 0
        if codec == "hdf5":
            import h5py

            self._f = h5py.File(str(self.path), "w")
            dtype = np.uint8 if self.bit_depth == 8 else np.uint16
            self._ds = self._f.create_dataset("frames", (n_frames, height, width), dtype=dtype,
                                              chunks=(1, height, width))
            self._ds.attrs["bit_depth"] = self.bit_depth
            if times_s is not None:
                ts = self._f.create_dataset("timestamps", data=np.asarray(times_s, np.float64) * 1e3)
                ts.attrs["units"] = "ms"
        else:
            import tifffile

            self._f = tifffile.TiffWriter(str(self.path))

    def _pixels(self, img: np.ndarray) -> np.ndarray:
        if self.bit_depth == 8:
            return img
        step = (2 ** self.bit_depth - 1) / 255.0
        v = img.astype(np.float64) * step + self._rng.uniform(-0.5, 0.5, img.shape) * step
        return np.clip(np.round(v), 0, 2 ** self.bit_depth - 1).astype(np.uint16)

    def write(self, img: np.ndarray) -> None:
        px = self._pixels(img)
        if self.codec == "hdf5":
            self._ds[self.n] = px
        else:
            self._f.write(px, photometric="minisblack", contiguous=False, metadata=None)
        self.n += 1

    def close(self) -> None:
        self._f.close()

    def abort(self) -> None:
        """Close what was written, if it can be, and remove it."""
        try:
            self.close()
        except Exception:  # pragma: no cover - best effort on an error path
            pass
        self.path.unlink(missing_ok=True)


def open_sink(path: Path, codec: str, ext: str, fps: float, width: int, height: int, *,
              qscale: int, n_frames: int = 0, bit_depth: int = 8, times_s: np.ndarray | None = None,
              rng: np.random.Generator | None = None, colour: bool = False
              ) -> VideoSink | PngFolderSink | CameraFileSink:
    """The sink of a codec: a video, a PNG folder, or a camera file (hdf5, tiff: `n_frames`, `bit_depth`,
    `times_s`, `rng` are theirs; camera files are grey). `colour`: a video of colour frames."""
    if codec == "png":
        return PngFolderSink(path)
    if codec in ("hdf5", "tiff"):
        return CameraFileSink(path, codec, n_frames, width, height, bit_depth=bit_depth, times_s=times_s, rng=rng)
    return VideoSink(path, codec, ext, fps, width, height, qscale=qscale, colour=colour)


class StagedFiles:
    """Outputs written under hidden temporary names in the target folder and
    renamed into place together by `commit()` (the truth file last, so its
    presence means a complete scene). `discard()` removes the temporaries."""

    def __init__(self, outdir: Path) -> None:
        self.outdir = Path(outdir)
        self.tag = uuid.uuid4().hex[:8]
        self._pending: list[tuple[Path, Path]] = []

    def temp_for(self, final: Path) -> Path:
        tmp = final.with_name(f".{final.name}.tmp-{self.tag}")
        self._pending.append((tmp, final))
        return tmp

    @property
    def pending(self) -> list[tuple[Path, Path]]:
        """(temporary path, final path) of every output staged so far."""
        return list(self._pending)

    def write_bytes(self, final: Path, data: bytes) -> None:
        tmp = self.temp_for(final)
        with open(tmp, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())

    def commit(self) -> None:
        for tmp, final in self._pending:
            if final.is_dir() and not final.is_symlink():
                shutil.rmtree(final)
            os.replace(tmp, final)
        self._pending.clear()

    def discard(self) -> None:
        for tmp, _ in self._pending:
            if tmp.is_dir():
                shutil.rmtree(tmp, ignore_errors=True)
            else:
                tmp.unlink(missing_ok=True)
        self._pending.clear()


def json_bytes(obj: Any, *, indent: int | None = 2) -> bytes:
    return (dumps(clean(obj), indent=indent) + "\n").encode()


def csv_bytes(header: list[str], rows: list[tuple]) -> bytes:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(header)
    for r in rows:
        w.writerow([f"{v:.3f}" if isinstance(v, float) else v for v in r])
    return buf.getvalue().encode()
