"""Batch ingest: find runs in a folder by file stem.

A run is `<stem>.json` (metadata) beside a video `<stem>.<ext>` or a frame
folder `<stem>/` or `<stem>_frames/`, with an optional rig log
`<stem>.rig.csv`, `<stem>.rig.jsonl`, `<stem>.csv` or `<stem>.jsonl`.
`<stem>.truth.json` files (synthetic answers) are not metadata.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

VIDEO_EXTS = (".mp4", ".avi", ".mkv", ".mov", ".m4v")
RIG_SUFFIXES = (".rig.csv", ".rig.jsonl", ".csv", ".jsonl")


@dataclass(frozen=True)
class Candidate:
    stem: str
    video: Path | None
    meta: Path
    rig_log: Path | None


def find_runs(folder: Path) -> list[Candidate]:
    out = []
    for meta in sorted(folder.glob("*.json")):
        stem = meta.name[:-5]
        if stem.endswith((".truth", ".rig", ".manifest")) or meta.name == "manifest.json":
            continue
        video = next((folder / f"{stem}{e}" for e in VIDEO_EXTS + tuple(x.upper() for x in VIDEO_EXTS)
                      if (folder / f"{stem}{e}").is_file()), None)
        if video is None:
            video = next((d for d in (folder / stem, folder / f"{stem}_frames") if d.is_dir()), None)
        rig = next((folder / f"{stem}{s}" for s in RIG_SUFFIXES if (folder / f"{stem}{s}").is_file()), None)
        out.append(Candidate(stem, video, meta, rig))
    return out
