"""`--with-raw`: the run's raw inputs, bit-exact, from the archive's raw/ arrays.

    raw/<run_id>/<video file name>                 a video file, as ingested
    raw/<run_id>/<folder name>/<frame file names>  a frame folder, as ingested
    raw/<run_id>/<rig log file name>               the rig log, when one was given

Every file's sha256 is computed while it is written, and the video (or the
frame folder, hashed as `heaparchive.inputs.video.sha256_of` does) and the rig
log are checked against the sha256 recorded at ingest: a mismatch is an error,
not a silently different copy.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..archive import layout
from ..errors import ArchiveError, InputError
from .names import check_file_name


@dataclass
class RawFile:
    path: Path          # absolute path written
    size: int
    sha256: str


def _write_stream(path: Path, pieces) -> RawFile:
    h = hashlib.sha256()
    size = 0
    with open(path, "xb") as fh:
        for b in pieces:
            fh.write(b)
            h.update(b)
            size += len(b)
    return RawFile(path, size, h.hexdigest())


def _name(value, fallback: str, what: str) -> str:
    try:
        return check_file_name(value, what)
    except InputError:
        return fallback


def _split_frames(arr, offsets: np.ndarray, names: list[str], folder: Path) -> tuple[list[RawFile], str]:
    """Cut the concatenated frame bytes at `offsets` into files; return them and the folder sha256."""
    folder_hash = hashlib.sha256()
    out: list[RawFile] = []
    i, fh, h, written = -1, None, None, 0

    def start(k: int):
        nonlocal fh, h, written
        name = names[k]
        size = int(offsets[k + 1] - offsets[k])
        folder_hash.update(name.encode() + b"\0")
        folder_hash.update(size.to_bytes(8, "little"))
        fh, h, written = open(folder / name, "xb"), hashlib.sha256(), 0

    def finish(k: int):
        fh.close()
        out.append(RawFile(folder / names[k], written, h.hexdigest()))

    n = len(names)
    pos = 0
    try:
        if n:
            i = 0
            start(0)
        for piece in layout.read_bytes(arr):
            mv = memoryview(piece)
            while len(mv):
                while i < n and pos >= offsets[i + 1]:  # zero-size frames, or end of frame reached
                    finish(i)
                    i += 1
                    if i < n:
                        start(i)
                if i >= n:
                    raise ArchiveError(f"{folder.name}: raw/frames holds more bytes than its offsets say")
                take = int(min(len(mv), offsets[i + 1] - pos))
                chunk = mv[:take]
                fh.write(chunk)
                h.update(chunk)
                folder_hash.update(chunk)
                written += take
                pos += take
                mv = mv[take:]
        while i < n:
            if pos < offsets[i + 1]:
                raise ArchiveError(f"{folder.name}: raw/frames is shorter than its offsets say")
            finish(i)
            i += 1
            if i < n:
                start(i)
    finally:
        if fh is not None and not fh.closed:
            fh.close()
    return out, folder_hash.hexdigest()


def write_raw(run_group, dest: Path) -> list[RawFile]:
    """Write the raw inputs of one run (an archive run group) under `dest` (created)."""
    dest.mkdir(parents=True, exist_ok=False)
    ingest = dict(run_group.attrs.get("ingest", {}))
    raw = run_group["raw"]
    files: list[RawFile] = []
    used: set[str] = set()
    if "video" in raw:
        arr = raw["video"]
        name = _name(arr.attrs.get("filename") or ingest.get("video_name"), "video.bin", "video file name")
        f = _write_stream(dest / name, layout.read_bytes(arr))
        want = arr.attrs.get("sha256") or ingest.get("video_sha256")
        if want and f.sha256 != want:
            raise ArchiveError(f"raw video of {run_group.basename}: sha256 {f.sha256} differs from the ingested {want}")
        files.append(f)
        used.add(name.lower())
    elif "frames" in raw:
        arr = raw["frames"]
        names = list(arr.attrs.get("names") or [])
        offsets = np.asarray(raw["frame_offsets"][:], dtype=np.int64)
        if len(offsets) != len(names) + 1 or offsets[0] != 0 or offsets[-1] != arr.shape[0] \
                or np.any(np.diff(offsets) < 0):
            raise ArchiveError(f"raw frames of {run_group.basename}: frame_offsets do not match the stored bytes")
        names = [check_file_name(n, "frame file name") for n in names]
        if len({n.lower() for n in names}) != len(names):
            raise InputError(f"raw frames of {run_group.basename}: frame file names collide")
        folder_name = _name(arr.attrs.get("folder"), "frames", "frame folder name")
        folder = dest / folder_name
        folder.mkdir()
        frames, digest = _split_frames(arr, offsets, names, folder)
        want = arr.attrs.get("sha256") or ingest.get("video_sha256")
        if want and digest != want:
            raise ArchiveError(f"raw frames of {run_group.basename}: sha256 {digest} differs from the ingested {want}")
        files.extend(frames)
        used.add(folder_name.lower())
    if "rig_log" in raw:
        arr = raw["rig_log"]
        name = _name(arr.attrs.get("filename") or ingest.get("rig_log_name"), "rig_log.csv", "rig log file name")
        if name.lower() in used:
            name = f"rig_log-{name}"
        f = _write_stream(dest / name, layout.read_bytes(arr))
        want = arr.attrs.get("sha256") or ingest.get("rig_log_sha256")
        if want and f.sha256 != want:
            raise ArchiveError(f"raw rig log of {run_group.basename}: sha256 {f.sha256} differs from the ingested {want}")
        files.append(f)
    return files
