"""Video input: probe without decoding everything, and read frames by range.

A run's frames come from a video file (PyAV/FFmpeg: MP4, AVI, MKV, MOV
with H.264, MPEG-4, MJPEG, FFV1...), a folder of numbered PNG/TIFF images, or
a scientific camera's file (an HDF5 frame dataset, a multi-page TIFF: see
`camera_files`). `probe` demuxes every packet (so a truncated file is caught), counts
the frames itself (container frame counts lie), and decodes the last GOP.
Frame times come from packet timestamps, so jittered or dropped frames keep
their true times. `read_frames` yields greyscale uint8 frames of a frame range
after an exact keyframe seek: the luma, or for colour footage the projection
`inputs.colour` chose for the run (its `colour=` hook converts each frame as
it is decoded).
"""

from __future__ import annotations

import hashlib
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Iterator

import numpy as np

from ..errors import VideoError

FRAME_EXTS = (".png", ".tif", ".tiff")


@dataclass(frozen=True)
class VideoInfo:
    """What the probe found. `t_video_s[i]` is the time of frame i (0 = first frame)."""

    kind: str  # "file" (a video), "frames" (a folder), "hdf5" or "tiff" (a camera file)
    n_frames: int
    width: int
    height: int
    fps: float
    fps_source: str  # "container", "metadata"
    codec: str
    t_video_s: np.ndarray
    pts: np.ndarray  # int64 presentation timestamps (file) or frame numbers (frames)
    keyframe: np.ndarray  # bool per frame: a seek can start here
    notes: tuple[str, ...] = ()  # things the user should know (e.g. timestamps overridden)
    depth_bits: int = 8  # significant bits of 16-bit pixels (12 for 12-bit data in 16-bit TIFF; 0: unknown)
    dataset: str = ""  # kind "hdf5": the frame dataset's path in the file

    def to_attrs(self) -> dict:
        d = {"kind": self.kind, "n_frames": self.n_frames, "width": self.width, "height": self.height,
             "fps": self.fps, "fps_source": self.fps_source, "codec": self.codec, "depth_bits": self.depth_bits}
        return {**d, "dataset": self.dataset} if self.dataset else d


def _natural_key(name: str) -> list:
    return [int(s) if s.isdigit() else s for s in re.split(r"(\d+)", name)]


def list_frame_files(folder: Path) -> list[Path]:
    files = sorted((p for p in folder.iterdir() if p.suffix.lower() in FRAME_EXTS and p.is_file()),
                   key=lambda p: _natural_key(p.name))
    return files


def _av():
    import av  # imported lazily: a light CLI start

    return av


def _probe_frames(folder: Path, fps: float | None) -> VideoInfo:
    import cv2

    files = list_frame_files(folder)
    if not files:
        raise VideoError(f"video: frame folder {folder.name} holds no PNG or TIFF frames")
    if fps is None:
        raise VideoError("metadata: camera.fps is required for a frame folder")
    size = None
    depth = None
    top = 0  # the largest pixel value of 16-bit frames: their significant bits
    for p in files:
        img = cv2.imread(str(p), cv2.IMREAD_UNCHANGED)
        if img is None:
            raise VideoError(f"video: frame {p.name} is not a readable image")
        if img.dtype not in (np.uint8, np.uint16):
            raise VideoError(f"video: frame {p.name} has {img.dtype} pixels (expected 8- or 16-bit integers)")
        if depth is None:
            depth = img.dtype
        elif img.dtype != depth:
            raise VideoError(f"video: frame folder mixes 8- and 16-bit frames ({p.name} is {img.dtype.itemsize * 8}-bit, "
                             f"{files[0].name} {np.dtype(depth).itemsize * 8}-bit)")
        if img.dtype == np.uint16:
            top = max(top, int(img.max()))
        s = img.shape[:2]
        if size is None:
            size = s
        elif s != size:
            raise VideoError(f"video: frame folder has mixed sizes ({p.name} is {s[1]}x{s[0]}, "
                             f"{files[0].name} is {size[1]}x{size[0]})")
    n = len(files)
    idx = np.arange(n, dtype=np.int64)
    return VideoInfo("frames", n, size[1], size[0], float(fps), "metadata", files[0].suffix.lower().lstrip("."),
                     idx / float(fps), idx, np.ones(n, bool), depth_bits=max(8, int(top).bit_length()))


def _probe_file(path: Path, fps: float | None) -> VideoInfo:
    av = _av()
    try:
        container = av.open(str(path))
    except Exception as e:  # av.error.* for every FFmpeg failure
        raise VideoError(f"video: {path.name} is not a readable video ({_short(e)})") from None
    with container:
        if not container.streams.video:
            raise VideoError(f"video: {path.name} has no video stream")
        stream = container.streams.video[0]
        pts, keys = _packet_times(container, stream, path.name)
        if not pts:
            raise VideoError(f"video: {path.name} holds no frames")
        declared = stream.frames or 0
        if declared and len(pts) < declared:
            raise VideoError(f"video: {path.name} is truncated ({len(pts)} of {declared} frames present)")
        rate = stream.average_rate or stream.guessed_rate or stream.base_rate
        tb = float(stream.time_base) if stream.time_base else (1.0 / float(rate) if rate else None)
        if not declared and container.duration and tb and len(pts) > 1:
            # no frame count in the container (e.g. Matroska): compare the stated duration
            span = (max(pts) - min(pts)) * tb
            step = span / (len(pts) - 1)
            stated = container.duration / 1e6 - float((stream.start_time or 0) * tb)
            if span + step < 0.97 * stated - 2 * step:
                raise VideoError(f"video: {path.name} is truncated ({span + step:.2f} s of {stated:.2f} s present)")
        width, height = stream.codec_context.width, stream.codec_context.height
        codec = stream.codec_context.name
    order = np.argsort(np.asarray(pts, dtype=np.int64), kind="stable")
    pts_a = np.asarray(pts, dtype=np.int64)[order]
    keys_a = np.asarray(keys, dtype=bool)[order]
    keys_a[0] = True
    n = len(pts_a)
    notes: list[str] = []
    if fps is not None:
        t = np.arange(n) / float(fps)
        fps_used, src = float(fps), "metadata"
        steps = np.diff(pts_a)
        if n > 2 and steps.size and np.median(steps) > 0 and steps.max() > 1.5 * np.median(steps):
            notes.append("the video's timestamps show gaps (dropped frames?) but camera.fps overrides them; "
                         "leave camera.fps out to use the true frame times")
    else:
        if tb is None or not rate:
            raise VideoError(f"video: {path.name} has no frame rate; give camera.fps in the metadata")
        t = (pts_a - pts_a[0]) * tb
        fps_used, src = float(rate), "container"
        if n > 1 and np.any(np.diff(t) <= 0):
            t = np.arange(n) / fps_used  # broken timestamps: fall back to the nominal rate
    info = VideoInfo("file", n, int(width), int(height), fps_used, src, codec, t, pts_a, keys_a, tuple(notes))
    _check_tail_decodes(path, info)
    return info


def _packet_times(container, stream, name: str) -> tuple[list[int], list[bool]]:
    """Timestamps (pts, else dts, else the packet's index) and keyframe flags of the
    stream's non-empty packets, in file order."""
    pts: list[int] = []
    keys: list[bool] = []
    try:
        for packet in container.demux(stream):
            if packet.size == 0:
                continue
            pts.append(packet.pts if packet.pts is not None else (packet.dts if packet.dts is not None else len(pts)))
            keys.append(bool(packet.is_keyframe))
    except Exception as e:
        raise VideoError(f"video: {name} is damaged or truncated ({_short(e)})") from None
    return pts, keys


def _short(e: Exception) -> str:
    msg = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
    return msg[:160]


def _check_tail_decodes(path: Path, info: VideoInfo) -> None:
    """Decode from the last keyframe to the end: catches a truncated final GOP."""
    last_key = int(np.flatnonzero(info.keyframe)[-1])
    n_expected = info.n_frames - last_key
    got = sum(1 for _ in read_frames(path, info, last_key, info.n_frames))
    if got < n_expected:
        raise VideoError(f"video: {path.name} is truncated (the last {n_expected - got} frames do not decode)")


def probe(path: str | Path, fps: float | None = None, dataset: str | None = None) -> VideoInfo:
    """Open a video file, frame folder or camera file, check every frame is there, and describe it.
    `dataset`: the frame dataset of an HDF5 file (default: its only 3-D dataset)."""
    from . import camera_files

    p = Path(path)
    if not p.exists():
        raise VideoError(f"video not found: {p}")
    kind = camera_files.kind_of(p) if p.is_file() else None
    if dataset is not None and kind != "hdf5":
        raise VideoError(f"--dataset names a dataset of an HDF5 file; {p.name} is not one")
    if p.is_dir():
        return _probe_frames(p, fps)
    if not p.is_file():
        raise VideoError(f"video not found: {p}")
    if p.stat().st_size == 0:
        raise VideoError(f"video: {p.name} is empty (0 bytes)")
    if kind == "hdf5":
        from .camera_hdf5 import probe_hdf5

        return probe_hdf5(p, fps, dataset)
    if kind == "tiff":
        from .camera_tiff import probe_tiff

        return probe_tiff(p, fps)
    return _probe_file(p, fps)


def _gray(frame) -> np.ndarray:
    """Luma plane of a decoded frame as a (h, w) uint8 array, without a colour conversion when possible."""
    fmt = frame.format.name
    if fmt in ("yuv420p", "yuvj420p", "yuv422p", "yuvj422p", "yuv444p", "yuvj444p", "gray", "nv12", "yuv411p", "yuv410p"):
        plane = frame.planes[0]
        buf = np.frombuffer(plane, np.uint8).reshape(plane.height, plane.line_size)
        return buf[: frame.height, : frame.width]
    return frame.to_ndarray(format="gray")


def is_intra(info: VideoInfo) -> bool:
    """Every frame is a seek point (MJPEG, PNG folders, all-intra encodes): frames
    can be skipped without decoding them."""
    return bool(info.keyframe.all())


def read_frames(path: str | Path, info: VideoInfo, start: int = 0, stop: int | None = None, *,
                step: int = 1, threads: int = 1, indices: np.ndarray | None = None,
                crop: tuple[int, int, int, int] | None = None,
                keyframes_only: bool = False, stats: dict | None = None,
                colour=None) -> Iterator[tuple[int, np.ndarray]]:
    """Yield (index, grey uint8 frame) for frames start, start+step, ... < stop,
    or for the sorted frame `indices` when given.

    Seeks exactly: to the last keyframe at or before the first wanted frame, then
    decodes forward and matches frames to indices by their timestamps. Frames
    that are not wanted are not decoded when the video is all-intra;
    `keyframes_only` decodes only seek points (a cheap coarse pass over
    inter-coded video). `crop` = (row0, row1, col0, col1) keeps only that part.
    `stats["decoded"]` (when given) counts the frames actually decoded.
    `colour` (a `colour.Projection`; None: the luma, as ever) converts each
    decoded colour frame into the grey picture measured (`inputs.colour`)."""
    wanted = _wanted_frames(info, start, stop, step, indices, keyframes_only)
    if wanted.size == 0:
        return
    box = crop if crop is not None else (0, info.height, 0, info.width)
    if info.kind != "file":
        yield from _read_intra(Path(path), info, wanted, box, stats, colour)
    else:
        yield from _decode_video_file(Path(path), info, wanted, box, threads=threads, keyframes_only=keyframes_only,
                                      stats=stats, colour=colour)


def _wanted_frames(info: VideoInfo, start: int, stop: int | None, step: int, indices: np.ndarray | None,
                   keyframes_only: bool) -> np.ndarray:
    """The frame indices `read_frames` yields (int64, sorted; possibly none)."""
    if indices is None:
        stop = info.n_frames if stop is None else min(stop, info.n_frames)
        if start >= stop:
            return np.zeros(0, np.int64)
        wanted = np.arange(start, stop, step, dtype=np.int64)
    else:
        wanted = np.asarray(indices, dtype=np.int64)
        wanted = wanted[(wanted >= 0) & (wanted < info.n_frames)]
    if keyframes_only:
        wanted = wanted[info.keyframe[wanted]]
    return wanted


def _count_decoded(stats: dict | None) -> None:
    if stats is not None:
        stats["decoded"] = stats.get("decoded", 0) + 1


def _read_intra(path: Path, info: VideoInfo, wanted: np.ndarray, box: tuple[int, int, int, int],
                stats: dict | None, colour=None) -> Iterator[tuple[int, np.ndarray]]:
    """`read_frames` of a frame folder or camera file: every frame read on its own, cropped to `box`
    (`colour`: a frame folder's colour projection, `inputs.colour`; camera files are grey)."""
    if info.kind == "hdf5":
        from .camera_hdf5 import read_hdf5

        frames = read_hdf5(path, info.dataset, info.depth_bits, wanted, box)
    elif info.kind == "tiff":
        from .camera_tiff import read_tiff

        frames = read_tiff(path, info.depth_bits, wanted, box)
    elif colour is not None:
        files = list_frame_files(path)
        frames = ((i, colour.image_file(files[i], info.depth_bits, box)) for i in (int(k) for k in wanted))
    else:
        r0, r1, c0, c1 = box
        frames = ((i, img[r0:r1, c0:c1]) for i, img in _read_frame_files(path, wanted, info.depth_bits))
    for i, img in frames:
        _count_decoded(stats)
        yield i, img


class _FrameClock:
    """The frame index of each decoded frame: by its timestamp, or counted on
    from the seek point when a decoder drops it."""

    def __init__(self, info: VideoInfo, seek_from: int):
        self.pts_to_idx = {int(v): i for i, v in enumerate(info.pts)}
        self.seek_from = seek_from
        self.counter: int | None = None

    def index(self, frame) -> int:
        if frame.pts is not None and int(frame.pts) in self.pts_to_idx:
            return self.pts_to_idx[int(frame.pts)]
        self.counter = self.seek_from if self.counter is None else self.counter + 1
        return self.counter


def _open_stream(container, info: VideoInfo, seek_from: int, *, threads: int, keyframes_only: bool):
    """The video stream set up for decoding (threads, keyframes only), seeked to frame `seek_from`."""
    stream = container.streams.video[0]
    if threads != 1:
        stream.thread_type = "AUTO"
        stream.codec_context.thread_count = threads
    if keyframes_only and not is_intra(info):
        stream.codec_context.skip_frame = "NONKEY"
    if seek_from > 0:
        container.seek(int(info.pts[seek_from]), stream=stream, backward=True, any_frame=False)
    return stream


def _decode_video_file(path: Path, info: VideoInfo, wanted: np.ndarray, box: tuple[int, int, int, int], *,
                       threads: int, keyframes_only: bool, stats: dict | None,
                       spans: list[np.ndarray] | None = None, colour=None) -> Iterator[tuple[int, np.ndarray]]:
    """`read_frames` of a video file: seek, then decode forward up to the last wanted frame; with
    `spans` (sorted, increasing frame indices each), that for every span in turn in one open file."""
    with _av().open(str(path)) as container:
        first = (spans[0] if spans else wanted)
        key_idx = np.flatnonzero(info.keyframe[: int(first[0]) + 1]) if first.size else np.zeros(0, np.int64)
        stream = _open_stream(container, info, int(key_idx[-1]) if len(key_idx) else 0, threads=threads,
                              keyframes_only=keyframes_only)
        for k, w in enumerate(spans if spans else [wanted]):
            if w.size:
                yield from _decode_span(container, stream, info, w, box, keyframes_only=keyframes_only,
                                        stats=stats, seek=k > 0, colour=colour)


def _decode_span(container, stream, info: VideoInfo, wanted: np.ndarray, box: tuple[int, int, int, int], *,
                 keyframes_only: bool, stats: dict | None, seek: bool, colour=None) -> Iterator[tuple[int, np.ndarray]]:
    """The wanted frames from the seek point at or before the first one (sought first when `seek`:
    the stream was opened there otherwise) up to the last one."""
    want = np.zeros(info.n_frames, bool)
    want[wanted] = True
    last = int(wanted[-1])
    key_idx = np.flatnonzero(info.keyframe[: int(wanted[0]) + 1])
    seek_from = int(key_idx[-1]) if len(key_idx) else 0
    if seek:
        container.seek(int(info.pts[seek_from]), stream=stream, backward=True, any_frame=False)
    clock = _FrameClock(info, seek_from)
    skip_packets = is_intra(info) or keyframes_only

    def emit(frames):
        """The wanted frames among `frames`, then None once past the last one."""
        r0, r1, c0, c1 = box
        for frame in frames:
            _count_decoded(stats)
            i = clock.index(frame)
            if i > last:
                yield None
                return
            if want[i]:
                yield i, _gray(frame)[r0:r1, c0:c1] if colour is None else colour.av_frame(frame, box)

    for packet in container.demux(stream):
        if skip_packets and packet.size and packet.pts is not None:
            k = clock.pts_to_idx.get(int(packet.pts))
            if k is not None and not want[k]:
                if k > last:
                    break  # past the last wanted frame: flush what the decoder holds
                continue
        for item in emit(packet.decode()):
            if item is None:
                return
            yield item
    else:
        return  # demux ended: its final empty packet already flushed the decoder
    for item in emit(stream.codec_context.decode(None)):
        if item is None:
            return
        yield item


def read_spans(path: str | Path, info: VideoInfo, spans: list[np.ndarray], *, threads: int = 1,
               crop: tuple[int, int, int, int] | None = None, stats: dict | None = None, colour=None
               ) -> Iterator[tuple[int, np.ndarray]]:
    """`read_frames` of each of `spans` (sorted frame indices, one span after the other, each best
    starting at a seek point) in turn, from one open file: a seek between spans costs next to
    nothing, where opening the file again costs a few milliseconds."""
    spans = [np.asarray(w, dtype=np.int64) for w in spans]
    spans = [w[(w >= 0) & (w < info.n_frames)] for w in spans]
    spans = [w for w in spans if w.size]
    if not spans:
        return
    box = crop if crop is not None else (0, info.height, 0, info.width)
    if info.kind != "file":
        for w in spans:
            yield from _read_intra(Path(path), info, w, box, stats, colour)
        return
    yield from _decode_video_file(Path(path), info, spans[0], box, threads=threads, keyframes_only=False,
                                  stats=stats, spans=spans, colour=colour)


def _read_frame_files(folder: Path, indices: np.ndarray, depth_bits: int = 8) -> Iterator[tuple[int, np.ndarray]]:
    """Grey uint8 frames. 16-bit frames are scaled by the folder's significant
    bits (`VideoInfo.depth_bits`, the same for every frame), not by OpenCV's
    fixed 1/256: 12-bit data in 16-bit TIFF would otherwise keep 16 grey levels.
    Unknown (0: a run ingested before the bits were stored) reads them as
    full 16-bit, as then."""
    import cv2

    from .camera_files import to_grey8

    files = list_frame_files(folder)
    for i in (int(k) for k in indices):
        img = cv2.imread(str(files[i]), cv2.IMREAD_GRAYSCALE | cv2.IMREAD_ANYDEPTH)
        if img is None:
            raise VideoError(f"video: frame {files[i].name} is not a readable image")
        yield i, to_grey8(img, depth_bits)


def sha256_of(path: str | Path, chunk: int = 1 << 22) -> str:
    """sha256 of a file, or of a frame folder (names and bytes of its frames, in order)."""
    p = Path(path)
    h = hashlib.sha256()
    if p.is_dir():
        for f in list_frame_files(p):
            h.update(f.name.encode() + b"\0")
            h.update(f.stat().st_size.to_bytes(8, "little"))
            with open(f, "rb") as fh:
                while b := fh.read(chunk):
                    h.update(b)
        return h.hexdigest()
    with open(p, "rb") as fh:
        while b := fh.read(chunk):
            h.update(b)
    return h.hexdigest()
