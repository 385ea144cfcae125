"""Ingest: validate a run's inputs, then store them in one commit.

Decide, then act: `plan_ingest` reads and checks everything (metadata schema,
rig log, a full demux of the video or a camera file's structure and sampled
frames, sha256) without touching the archive;
`ingest` commits only a plan that passed. A video already in the archive (same
sha256) is reported and nothing is written; that check needs only the
metadata and the sha256, not the full demux, so re-scanning a folder of runs
that are already archived (the nightly batch ingest) stays cheap.

The commit happens under the archive's lock (local) or with a retry on
conflicts (object stores), and the duplicate checks (sha256, run id) are made
again on the tip of main inside it: two ingests of the same video at once
store it once.
"""

from __future__ import annotations

import datetime as dt
import hashlib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ...archive import layout
from ...archive.location import parse_location
from ...archive.space import check_room
from ...archive.repo import Archive
from ...errors import InputError, NotFoundError
from ...inputs import metadata as md
from ...inputs import video as vid
from ...inputs.rig_check import check_rig_log
from ...inputs.riglog import RigLog, load_rig_log


@dataclass
class IngestPlan:
    video_path: Path
    meta: dict
    info: vid.VideoInfo
    sha256: str
    run_id: str
    rig: RigLog | None
    rig_bytes: bytes | None
    rig_name: str | None
    warnings: list[str] = field(default_factory=list)


@dataclass
class IngestResult:
    run_id: str
    status: str  # "ingested" | "exists"
    sha256: str
    n_frames: int
    fps: float
    snapshot: str | None
    warnings: list[str]

    def to_dict(self) -> dict:
        return {"run_id": self.run_id, "status": self.status, "sha256": self.sha256, "n_frames": self.n_frames,
                "fps": self.fps, "snapshot": self.snapshot, "warnings": self.warnings}


def plan_ingest(video_path: str | Path, meta_path: str | Path, rig_log_path: str | Path | None = None, *,
                sha256: str | None = None, meta: dict | None = None, dataset: str | None = None) -> IngestPlan:
    """Read and check every input; raise an InputError naming the first problem. `dataset`: an HDF5
    file's frame dataset (default: its only 3-D one)."""
    meta = md.load_metadata(meta_path) if meta is None else meta
    vpath = Path(video_path)
    info = vid.probe(vpath, meta.get("camera", {}).get("fps"), dataset)
    md.check_against_video(meta, info.width, info.height)
    rig = rig_bytes = rig_name = None
    warnings: list[str] = list(info.notes)
    if rig_log_path is not None:
        rig, rig_bytes = load_rig_log(rig_log_path)
        rig_name = Path(rig_log_path).name
        warnings += check_rig_log(rig, meta, info.t_video_s)
    warnings += _nominal_warnings(meta, rig_log_path)
    sha = sha256 or vid.sha256_of(vpath)
    run_id = md.derive_run_id(meta, vpath.name, sha)
    return IngestPlan(vpath, meta, info, sha, run_id, rig, rig_bytes, rig_name, warnings)


def _raw_writer(plan: IngestPlan):
    path = plan.video_path

    def write(raw) -> None:
        if _stored_as(plan.info) == "file":
            size = path.stat().st_size

            def pieces():
                with open(path, "rb") as fh:
                    while b := fh.read(layout.RAW_CHUNK):
                        yield b

            layout.write_bytes(raw, "video", pieces(), size, sha256=plan.sha256, filename=path.name)
        else:
            files = vid.list_frame_files(path)
            sizes = [f.stat().st_size for f in files]
            offsets = [0]
            for s in sizes:
                offsets.append(offsets[-1] + s)
            layout.write_bytes(raw, "frames", (f.read_bytes() for f in files), offsets[-1], sha256=plan.sha256,
                               folder=path.name, names=[f.name for f in files])
            layout._array(raw, "frame_offsets", np.asarray(offsets, dtype="int64"), ("file_edge",),
                          long_name="byte offset of each frame file in raw/frames")

    return write


def _stored_as(info: vid.VideoInfo) -> str:
    """How the raw bytes are kept (`ingest.video_kind`): "file" (a video or camera file, its bytes as they
    are) or "frames" (a folder's files one after the other)."""
    return "frames" if info.kind == "frames" else "file"


def _nominal_warnings(meta: dict, rig_log_path) -> list[str]:
    if rig_log_path is None and meta["feed"]["mode"] == "fixed":
        return ["fixed-h run without a rig log: h will be taken as the nominal feed.h_cm"]
    return []


def _existing(arch: Archive, sha: str, meta: dict, rig_log_path, dataset: str | None = None,
              meta_path=None) -> IngestResult | None:
    """The run that already holds this video, or None. A rig log given with it is still checked
    against that run (refused when it cannot be its log); one that differs from the stored log is
    not stored: a warning says how to replace it. So is another `dataset` of an HDF5 file: a file
    is one run."""
    root = arch.read().root
    rid = layout.sha_index(root).get(sha)
    if rid is None or not layout.has_run(root, rid):
        return None
    g = layout.run_group(root, rid)
    warnings = []  # nothing is written: no word on a missing rig log
    changed = _meta_changes(dict(g.attrs["metadata"]), meta)
    if changed:
        warnings.append(f"run {rid} is already in the archive with other metadata ({', '.join(changed)} differ); "
                        f"this one was not stored: `heaparchive amend {rid} --meta {meta_path or 'FILE'}` replaces it")
    if rig_log_path is not None:
        rig, data = load_rig_log(rig_log_path)
        warnings += check_rig_log(rig, meta, np.asarray(g["video/t_video_s"][:]))
        if hashlib.sha256(data).hexdigest() != dict(g.attrs["ingest"]).get("rig_log_sha256"):
            warnings.append(f"run {rid} is already in the archive with another rig log (or none); this one was "
                            f"not stored: `heaparchive amend {rid} --rig-log {Path(rig_log_path).name}` replaces it")
    v = dict(g.attrs.get("video", {}))
    if dataset is not None and dataset.strip("/") != str(v.get("dataset", "")).strip("/"):
        warnings.append(f"run {rid} holds this file's dataset {v.get('dataset')}; {dataset} was not stored "
                        "(one file is one run)")
    return IngestResult(rid, "exists", sha, int(v.get("n_frames", 0)), float(v.get("fps", 0.0)), None, warnings)


def _meta_changes(stored: dict, given: dict, prefix: str = "") -> list[str]:
    """The dotted keys whose values differ between the stored metadata and the given one (a run id the
    given file leaves out is derived, not a difference)."""
    out = []
    for k in sorted(set(stored) | set(given)):
        if not prefix and k == "run_id" and k not in given:
            continue
        a, b = stored.get(k), given.get(k)
        if isinstance(a, dict) and isinstance(b, dict):
            out += _meta_changes(a, b, f"{prefix}{k}.")
        elif a != b:
            out.append(f"{prefix}{k}")
    return out


def _open_existing(archive) -> Archive | None:
    loc = parse_location(archive)
    if loc.local is not None and not loc.exists():
        return None
    try:
        return Archive.open(loc)
    except NotFoundError:
        return None


def ingest(archive: str | Path | None, video_path: str | Path, meta_path: str | Path,
           rig_log_path: str | Path | None = None, *, repair: bool = False,
           dataset: str | None = None) -> IngestResult:
    """Validate, then store the run's raw inputs, frame index and parsed rig log in one commit.
    With `repair`, a video already in the archive has its stored copy re-hashed, and rewritten
    from this file when it is damaged (`heaparchive check`). `dataset`: an HDF5 file's frame
    dataset (default: its only 3-D one)."""
    meta = md.load_metadata(meta_path)
    vpath = Path(video_path)
    sha = None
    arch = _open_existing(archive)
    if arch is not None and (vpath.is_dir() or (vpath.is_file() and vpath.stat().st_size > 0)):
        try:
            sha = vid.sha256_of(vpath)
        except (OSError, InputError):
            sha = None  # let the full check name the problem
        if sha is not None:
            found = _existing(arch, sha, meta, rig_log_path, dataset, meta_path)
            if found is not None:
                return repair_raw(arch, found, vpath) if repair else found
    plan = plan_ingest(vpath, meta_path, rig_log_path, sha256=sha, meta=meta, dataset=dataset)
    loc = parse_location(archive)
    if loc.local is not None:  # a local folder can tell its free room: refuse at once rather than half-way
        check_room(loc.local, room_needed(plan), f"ingest {plan.run_id} ({plan.video_path.name})")
    arch = Archive.open(loc, create=True)
    return commit_plan(arch, plan)


#: room asked for beyond the raw bytes: the frame index, manifests, snapshot, catalog (a few KB a
#: run, more for long videos) and the file system's own blocks, with room to spare
MARGIN_BYTES = 1 << 20


def room_needed(plan: IngestPlan) -> int:
    """Bytes an ingest of `plan` needs on the archive's disk: the raw inputs, the frame index
    (17 bytes a frame), 1 % for the file system's blocks and `MARGIN_BYTES`."""
    path = plan.video_path
    raw = sum(f.stat().st_size for f in vid.list_frame_files(path)) if path.is_dir() else path.stat().st_size
    raw += len(plan.rig_bytes or b"")
    return raw + 17 * plan.info.n_frames + raw // 100 + MARGIN_BYTES


def repair_raw(arch: Archive, found: IngestResult, vpath: Path) -> IngestResult:
    """Rewrite a run's stored video from the original file (the same sha256) when the stored copy
    does not hash to it; one commit ("repair RUN"). Status `repaired`, or `exists` when it was whole."""
    from ...archive.scrub import stored_digest

    rid = found.run_id
    if stored_digest(layout.run_group(arch.read().root, rid)) == found.sha256:
        found.warnings.append(f"run {rid}: its stored video is whole (sha256 matches); nothing to repair")
        return found
    info = vid.probe(vpath, None) if vpath.is_dir() else None
    stub = IngestPlan(vpath, {}, info or _FileKind(), found.sha256, rid, None, None, None)
    if arch.location.local is not None:
        check_room(arch.location.local, room_needed(stub), f"ingest --repair {rid}")

    def body(root) -> None:
        g = layout.run_group(root, rid)
        _raw_writer(stub)(g["raw"])

    arch.write(f"repair {rid}: raw video rewritten from {vpath.name}", body, command="repair", run_id=rid,
               input_sha256=found.sha256, needs_bytes=room_needed(stub))
    found.status, found.snapshot = "repaired", arch.last_commit
    return found


@dataclass
class _FileKind:
    """What `_raw_writer` and `room_needed` ask of a plan's probe, for a video file."""

    kind: str = "file"
    n_frames: int = 0


def write_plan(root, plan: IngestPlan) -> IngestResult:
    """Store a checked plan's run in the root group of an open transaction, deciding on
    what that tip holds (the same video: reported; the same run id: refused)."""
    info = plan.info
    existing = layout.sha_index(root).get(plan.sha256)
    if existing is not None:
        return IngestResult(existing, "exists", plan.sha256, info.n_frames, info.fps, None, plan.warnings)
    if layout.has_run(root, plan.run_id):
        raise InputError(f"run id {plan.run_id!r} is already in the archive with a different video; "
                         "give another run_id in the metadata")
    ingest_attrs = {
        "video_sha256": plan.sha256, "video_name": plan.video_path.name, "video_kind": _stored_as(info),
        "ingested_at": dt.datetime.now(dt.timezone.utc).isoformat(),
        "rig_log_sha256": hashlib.sha256(plan.rig_bytes).hexdigest() if plan.rig_bytes is not None else None,
        "rig_log_name": plan.rig_name, "warnings": plan.warnings,
    }
    layout.write_run_inputs(root, plan.run_id, meta=plan.meta, ingest=ingest_attrs, video=info.to_attrs(),
                            t_video_s=info.t_video_s, pts=info.pts, keyframe=info.keyframe,
                            raw_writer=_raw_writer(plan), rig=plan.rig, rig_bytes=plan.rig_bytes)
    return IngestResult(plan.run_id, "ingested", plan.sha256, info.n_frames, info.fps, None, plan.warnings)


def commit_plan(arch: Archive, plan: IngestPlan) -> IngestResult:
    """One commit of the run (its catalog entry is written in the same commit by `Archive.transaction`)."""
    res = arch.write(f"ingest {plan.run_id}", lambda root: write_plan(root, plan), command="ingest",
                     needs_bytes=room_needed(plan), run_id=plan.run_id, input_sha256=plan.sha256, video_name=plan.video_path.name)
    if res.status == "ingested":
        res.snapshot = arch.last_commit
    return res
