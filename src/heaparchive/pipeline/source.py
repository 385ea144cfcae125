"""Raw video out of the archive, into a local cache file the decoder can seek.

The archive keeps the bytes; FFmpeg wants a seekable file. A run's video is
extracted once to `<archive>/cache/<sha256>/<name>`, written to a temporary
name, checked against its sha256, then renamed: a crash never leaves a bad
cache entry, and a second process finds the finished one.
"""

from __future__ import annotations

import hashlib
import os
import shutil
from pathlib import Path

import numpy as np

from ..archive import layout
from ..archive.location import Location, scratch_dir
from ..errors import ArchiveError


def local_video(loc: Location, run_group) -> Path:
    """Path of the run's raw video (file or frame folder) in the local cache."""
    ingest = dict(run_group.attrs["ingest"])
    sha = ingest["video_sha256"]
    name = ingest["video_name"]
    final = loc.cache_dir / sha / name
    if final.exists():
        return final
    tmp = scratch_dir(loc)
    try:
        raw = run_group["raw"]
        if ingest.get("video_kind", "file") == "file":
            out = tmp / name
            h = hashlib.sha256()
            with open(out, "wb") as fh:
                for piece in layout.read_bytes(raw["video"]):
                    fh.write(piece)
                    h.update(piece)
            if h.hexdigest() != sha:
                raise ArchiveError(f"archive: stored video of run {run_group.basename} fails its sha256 check")
        else:
            out = tmp / name
            out.mkdir()
            names = list(raw["frames"].attrs["names"])
            offsets = np.asarray(raw["frame_offsets"][:])
            arr = raw["frames"]
            for i, fname in enumerate(names):
                (out / fname).write_bytes(np.asarray(arr[offsets[i]:offsets[i + 1]]).tobytes())
            from ..inputs.video import sha256_of

            if sha256_of(out) != sha:
                raise ArchiveError(f"archive: stored frames of run {run_group.basename} fail their sha256 check")
        final.parent.mkdir(parents=True, exist_ok=True)
        try:
            os.rename(out, final)
        except OSError:
            if not final.exists():
                raise
        return final
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
