"""Correcting an ingested run: its metadata or its rig log, replaced in one new commit.

Nothing is modified in place: the commit is a new version of the archive, so
the run as it was stays readable (`show RUN --at SNAPSHOT`, `heaparchive log`
names the commit `amend <run>`). The new inputs are checked exactly as at
ingest (the metadata schema and the video frame, the rig log against the
video's span and the feed; the stored rig log is checked again against new
metadata), and a refused amend writes nothing. The video cannot be replaced
(it is the run: ingest the right video as a new run), nor the run id.

The run's products are not touched: their provenance keys hash the camera,
cell and feed metadata and the rig log's sha256 (pipeline/provenance.py), so
after an amend that changes any of them the products are stale and the next
`heaparchive reprocess` (or `process RUN`) recomputes them; an amend of other
keys (notes, operator) leaves them current.
"""

from __future__ import annotations

import datetime as dt
import hashlib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..archive import layout
from ..archive.repo import Archive
from ..errors import InputError, MetadataError, SpecError
from ..inputs import metadata as md
from ..inputs.rig_check import check_rig_log
from ..inputs.riglog import RigLog, load_rig_log


@dataclass
class AmendResult:
    run_id: str
    status: str                      # "amended" | "unchanged"
    changed: list[str]               # "metadata", "rig_log"
    snapshot: str | None             # the amend's commit (None: nothing written)
    previous_snapshot: str           # the version before it: the run as it was
    stale: list[str] = field(default_factory=list)   # product stages now stale ("measure", "analysis")
    warnings: list[str] = field(default_factory=list)

    def to_dict(self) -> dict:
        return {"run_id": self.run_id, "status": self.status, "changed": self.changed, "snapshot": self.snapshot,
                "previous_snapshot": self.previous_snapshot, "stale": self.stale, "warnings": self.warnings}


@dataclass
class _Plan:
    meta: dict
    rig: RigLog | None
    rig_bytes: bytes | None
    rig_name: str | None
    changed: list[str]
    warnings: list[str]


def _plan(g, run_id: str, meta_path, rig_log_path) -> _Plan:
    """Read and check the new inputs against the stored run; raise InputError naming the first problem."""
    old_meta = dict(g.attrs["metadata"])
    video = dict(g.attrs["video"])
    meta = md.load_metadata(meta_path) if meta_path is not None else old_meta
    if meta.get("run_id", run_id) != run_id:
        raise MetadataError(f"amend: metadata run_id {meta['run_id']!r} is not {run_id!r}; a run's id cannot "
                            "change (ingest the video again with the new id)")
    md.check_against_video(meta, int(video["width"]), int(video["height"]))
    rig, data, name = None, None, None
    if rig_log_path is not None:
        rig, data = load_rig_log(rig_log_path)
        name = Path(rig_log_path).name
    stored_sha = dict(g.attrs["ingest"]).get("rig_log_sha256")
    check = rig if rig is not None else layout.read_rig(g)
    warnings = check_rig_log(check, meta, np.asarray(g["video/t_video_s"][:])) if check is not None else []
    changed = []
    if meta != old_meta:
        changed.append("metadata")
    if data is not None and hashlib.sha256(data).hexdigest() != stored_sha:
        changed.append("rig_log")
    return _Plan(meta, rig, data, name, changed, warnings)


def _stale(root, run_id: str) -> list[str]:
    """The product stages a reprocess with the run's pipeline would recompute (none: not processed)."""
    from ..pipeline.process import plan_run
    from ..pipeline.spec import load_spec

    g = layout.run_group(root, run_id)
    if "products" not in g:
        return []
    name = (dict(g["products"].attrs).get("provenance") or {}).get("pipeline") or "standard"
    try:
        rp = plan_run(root, run_id, load_spec(name))
    except SpecError:
        rp = plan_run(root, run_id, load_spec("standard"))
    return [s for s, stale in (("measure", rp.measure), ("analysis", rp.analysis)) if stale]


def amend(archive, run_id: str, *, meta_path: str | Path | None = None,
          rig_log_path: str | Path | None = None) -> AmendResult:
    """Replace a run's metadata and/or rig log in one commit (nothing written when they are the same)."""
    if meta_path is None and rig_log_path is None:
        raise InputError("amend: give --meta FILE and/or --rig-log FILE")
    arch = archive if isinstance(archive, Archive) else Archive.open(archive)
    before = arch.head()
    plan = _plan(layout.run_group(arch.read().root, run_id), run_id, meta_path, rig_log_path)
    if not plan.changed:
        return AmendResult(run_id, "unchanged", [], None, before, [], plan.warnings)

    def body(root) -> None:
        g = layout.run_group(root, run_id)
        ingest = dict(g.attrs["ingest"])
        if "rig_log" in plan.changed:
            sha = hashlib.sha256(plan.rig_bytes).hexdigest()
            layout.write_rig(g, plan.rig, plan.rig_bytes, sha256=sha, filename=plan.rig_name)
            ingest.update(rig_log_sha256=sha, rig_log_name=plan.rig_name)
        ingest["amended"] = [*ingest.get("amended", []), {
            "at": dt.datetime.now(dt.timezone.utc).isoformat(), "changed": plan.changed,
            "previous_snapshot": before, "warnings": plan.warnings}]
        g.attrs.update({"metadata": plan.meta, "ingest": ingest})

    arch.write(f"amend {run_id}: {', '.join(plan.changed)}", body, command="amend", run_id=run_id,
               changed=",".join(plan.changed))
    return AmendResult(run_id, "amended", plan.changed, arch.last_commit, before, _stale(arch.read().root, run_id),
                       plan.warnings)
