"""Batch ingest: find runs in a folder by file stem.

A run is `<stem>.json` (metadata) beside a video `<stem>.<ext>` (a camera
file `<stem>.h5`/`.tif` too, its frames found without `--dataset`) or a frame
folder `<stem>/` or `<stem>_frames/`, with an optional rig log
`<stem>.rig.csv`, `<stem>.rig.jsonl`, `<stem>.csv` or `<stem>.jsonl`.
`<stem>.truth.json` files (synthetic answers) are not metadata.

`ingest_folder` ingests each candidate in its own commit: runs already in the
archive (same video sha256) are reported as `exists` and cost only a hash, a
run that fails is named with its error and the others are still committed.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Callable

VIDEO_EXTS = (".mp4", ".avi", ".mkv", ".mov", ".m4v", ".h5", ".hdf5", ".tif", ".tiff")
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


def _source(c) -> str:
    """The file (or frame folder) a run came from, as the batch report names it."""
    return (c.video or c.meta).name


def ingest_folder(archive, folder: Path, *, on_run: Callable[[dict], None] | None = None) -> dict:
    """Ingest every run found in `folder`; one commit per new run.

    Returns {"runs": [per-run report], "failed": [stems], "counts": {...}}; each
    report has `stem`, `status` (ingested | exists | failed) and `run_id` or
    `error`. Any error of one run (even an unexpected one) is that run's
    failure; KeyboardInterrupt stops the batch (what was committed stays)."""
    from ...errors import HeapArchiveError, InputError
    from .run import ingest

    reports: list[dict] = []
    for c in find_runs(Path(folder)):
        try:
            if c.video is None:
                raise InputError(f"no video found for {c.meta.name} (expected {c.stem}.mp4/.avi/.mkv/.mov or a "
                                 f"frame folder {c.stem}/)")
            r = {"stem": c.stem, "source": _source(c), **ingest(archive, c.video, c.meta, c.rig_log).to_dict()}
        except HeapArchiveError as e:
            r = {"stem": c.stem, "source": _source(c), "run_id": None, "status": "failed", "error": str(e)}
        except Exception as e:  # noqa: BLE001 - one bad run must not stop the batch
            r = {"stem": c.stem, "source": _source(c), "run_id": None, "status": "failed",
                 "error": f"{type(e).__name__}: {e}"}
        reports.append(r)
        if on_run is not None:
            on_run(r)
    counts = {k: sum(r["status"] == k for r in reports) for k in ("ingested", "exists", "failed")}
    return {"runs": reports, "failed": [r["stem"] for r in reports if r["status"] == "failed"], "counts": counts}
