"""Raw video out of the archive, into a local cache file the decoder can seek.

The archive keeps the bytes; FFmpeg wants a seekable file. A run's video is
extracted once to `<cache>/<sha256>/<name>`, written into a scratch folder
`<cache>/.tmp-*`, checked against its sha256, then renamed: a crash never
leaves a bad cache entry, and a second process finds the finished one (or
makes its own and the first rename wins). Scratch folders left by a kill are
removed by the next extraction (see archive.location.clean_stale_scratch).
An entry whose size does not match the archive (damaged or cut by hand) is
extracted again.
"""

from __future__ import annotations

import hashlib
import os
import shutil
from pathlib import Path

import numpy as np

from ..archive import layout
from ..archive.location import Location, clean_stale_scratch, scratch
from ..archive.space import check_room, translated
from ..errors import DamagedError


def _cached_ok(final: Path, kind: str, expected: int, n_files: int | None) -> bool:
    try:
        if kind == "file":
            return final.is_file() and final.stat().st_size == expected
        files = [p for p in final.iterdir() if p.is_file()]
        return len(files) == n_files and sum(p.stat().st_size for p in files) == expected
    except OSError:
        return False


def local_video(loc: Location, run_group) -> Path:
    """Path of the run's raw video (file or frame folder) in the local cache."""
    ingest = dict(run_group.attrs["ingest"])
    sha = ingest["video_sha256"]
    name = ingest["video_name"]
    kind = ingest.get("video_kind", "file")
    raw = run_group["raw"]
    expected = layout.video_bytes(run_group)
    names = None if kind == "file" else list(raw["frames"].attrs["names"])
    final = loc.cache_dir / sha / name
    if loc.cache_dir.is_dir():
        clean_stale_scratch(loc.cache_dir)  # leftovers of killed runs: one listing, cheap
    if _cached_ok(final, kind, expected, None if names is None else len(names)):
        return final
    what = f"process {run_group.basename}: extracting its video into the cache"
    check_room(loc.cache_dir, expected + (1 << 20), what)
    with translated(what, loc.cache_dir, needed=expected), scratch(loc) as tmp:
        out = tmp / name
        if kind == "file":
            h = hashlib.sha256()
            with open(out, "wb") as fh:
                for piece in layout.read_bytes(raw["video"]):
                    fh.write(piece)
                    h.update(piece)
            if h.hexdigest() != sha:
                raise DamagedError(damaged_line(run_group.basename, "video"))
        else:
            out.mkdir()
            offsets = np.asarray(raw["frame_offsets"][:])
            arr = raw["frames"]
            for i, fname in enumerate(names):
                (out / fname).write_bytes(np.asarray(arr[offsets[i]:offsets[i + 1]]).tobytes())
            from ..inputs.video import sha256_of

            if sha256_of(out) != sha:
                raise DamagedError(damaged_line(run_group.basename, "frame folder"))
        final.parent.mkdir(parents=True, exist_ok=True)
        if final.exists() and not _cached_ok(final, kind, expected, None if names is None else len(names)):
            _discard(final, tmp)  # a damaged entry: move it aside (atomic) and drop it
        try:
            os.rename(out, final)
        except OSError:
            if not final.exists():
                raise
        return final


def damaged_line(run_id: str, what: str) -> str:
    return (f"archive: the stored {what} of run {run_id} differs from the one ingested (its sha256 does not match): "
            "the archive is damaged; run `heaparchive check` to see what else is, and how to restore")


def _discard(path: Path, tmp: Path) -> None:
    trash = tmp / ".damaged"
    try:
        os.rename(path, trash)
    except OSError:
        return
    if trash.is_dir():
        shutil.rmtree(trash, ignore_errors=True)
    else:
        trash.unlink(missing_ok=True)
