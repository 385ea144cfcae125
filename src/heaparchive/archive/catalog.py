"""The catalog table: one entry per run in the archive root, kept current by every commit.

    /catalog            attrs: format{version, columns}
        entries         str (N_BUCKETS,), one chunk per bucket: JSON {run_id: entry}

Listing, comparing and planning read this one small group instead of every
run's group (docs/benchmarks.md, catalog). An entry is the run's catalog row
(`row`) plus what planning needs without opening the run (under `PLAN`).

`Archive.transaction` calls `refresh` just before it commits, with the runs its
body changed (from the session's own list of changes), so every writer keeps
the table current without knowing of it, on the tip it wrote on. A run's bucket
is fixed by its id: a commit rewrites only the chunks of the runs it touched;
on object stores two writers of the same bucket conflict and the later one runs
its body again, of different buckets they rebase. An archive (or a version)
made before the table, or with a table of another format, has none that
`read` accepts: readers then scan the run groups, and the next commit builds
it whole.
"""

from __future__ import annotations

import hashlib
import json
from typing import Iterable

import numpy as np
import zarr

from .._json import dumps
from . import layout

GROUP = "catalog"
N_BUCKETS = 64

#: the catalog columns, one row per run (`heaparchive runs`; `--where` names them)
COLUMNS = ("run_id", "date", "mode", "material", "operator", "F_in_cm2_s", "h_cm", "h0_cm", "X_c_cm",
           "X_c_min_cm", "t_c_s", "theta_s_deg", "regime", "n_avalanches", "t0_video_s", "n_frames", "fps",
           "width", "height", "processed", "pipeline", "current", "input_sha256",
           "quality", "quality_flags", "quality_notes", "cell_length_cm", "cell_width_mm", "grain_diameter_mm",
           "h_at_transition_cm", "X_c_cm_stderr", "t_c_s_stderr", "theta_s_deg_stderr", "F_in_cm2_s_stderr",
           "h_cm_stderr", "t_c_sawtooth_s", "X_c_sawtooth_cm", "t_c_sawtooth_s_stderr", "X_c_sawtooth_cm_stderr")

#: the second t_c definition (the start of the sustained sawtooth) and its stderrs, beside the default t_c_s
SAWTOOTH_KEYS = ("t_c_sawtooth_s", "X_c_sawtooth_cm", "t_c_sawtooth_s_stderr", "X_c_sawtooth_cm_stderr")

#: the per-run values that carry a `<key>_stderr` sibling (CONTRACT.md)
STDERR_KEYS = ("X_c_cm", "t_c_s", "theta_s_deg", "F_in_cm2_s", "h_cm")

#: bump when `entry` changes what it derives from a run (a stored table of another format is rebuilt)
ENTRY_VERSION = 4
FORMAT = {"version": ENTRY_VERSION, "columns": list(COLUMNS)}

#: the metadata the provenance keys hash (`pipeline.provenance.measure_key`, `analysis_key`)
KEY_METADATA = ("camera", "cell", "feed")

#: the entry key of its planning inputs (`pipeline.process.plan_run` from an entry)
PLAN = "_plan"


def quality(summ: dict) -> dict:
    """A processed run's self-checks; runs processed before they existed have none (status None)."""
    return summ.get("quality") or ({"status": None, "flags": []} if summ else {})


def row(info: dict) -> dict:
    """The catalog row of a run from `layout.run_info`."""
    meta, summ, video = info["metadata"], info["summary"] or {}, info["video"]
    feed = meta.get("feed", {})
    prov = info["provenance"] or {}
    q = quality(summ)
    return {
        "run_id": info["run_id"], "date": meta.get("date"), "mode": feed.get("mode"),
        "material": (meta.get("material") or {}).get("name"), "operator": meta.get("operator"),
        "F_in_cm2_s": summ.get("F_in_cm2_s"), "h_cm": summ.get("h_cm", feed.get("h_cm")),
        "h0_cm": feed.get("h0_cm"), "X_c_cm": summ.get("X_c_cm"), "X_c_min_cm": summ.get("X_c_min_cm"),
        "t_c_s": summ.get("t_c_s"), "theta_s_deg": summ.get("theta_s_deg"), "regime": summ.get("regime"),
        "n_avalanches": summ.get("n_avalanches"), "t0_video_s": summ.get("t0_video_s"),
        "n_frames": video.get("n_frames"), "fps": video.get("fps"), "width": video.get("width"),
        "height": video.get("height"), "processed": bool(info["summary"]),
        "pipeline": prov.get("pipeline"), "input_sha256": info["ingest"].get("video_sha256"),
        "quality": q.get("status"), "quality_flags": [f["name"] for f in q.get("flags", [])],
        "quality_notes": [f["name"] for f in q.get("notes", [])],
        "cell_length_cm": (meta.get("cell") or {}).get("length_cm"),
        "cell_width_mm": (meta.get("cell") or {}).get("width_mm"),
        "grain_diameter_mm": (meta.get("material") or {}).get("grain_diameter_mm"),
        "h_at_transition_cm": summ.get("h_at_transition_cm"),
        **{f"{k}_stderr": (summ.get(f"{k}_stderr") if summ.get(k) is not None else None) for k in STDERR_KEYS},
        **{k: summ.get(k) for k in SAWTOOTH_KEYS},
    }


def entry(info: dict) -> dict:
    """A run's catalog entry: its row, and under `_plan` the inputs of its provenance
    keys and the keys its products were made with (None when not processed)."""
    meta = info["metadata"]
    steps = (info["provenance"] or {}).get("steps", {})
    plan = {"video_sha256": info["ingest"].get("video_sha256"), "rig_log_sha256": info["ingest"].get("rig_log_sha256"),
            **{k: meta.get(k) for k in KEY_METADATA},
            "measure_key": steps.get("measure", {}).get("key"), "analysis_key": steps.get("analysis", {}).get("key")}
    return {**row(info), PLAN: plan}


def public(e: dict) -> dict:
    """The row of an entry (without its planning inputs)."""
    return {k: v for k, v in e.items() if k != PLAN}


def bucket(run_id: str) -> int:
    return hashlib.sha256(run_id.encode()).digest()[0] % N_BUCKETS


def _table(root: zarr.Group) -> zarr.Array | None:
    """The entries array when the archive has a table of the current format."""
    if GROUP not in root:
        return None
    g = root[GROUP]
    if dict(g.attrs).get("format") != FORMAT or "entries" not in g:
        return None
    return g["entries"]


def read(root: zarr.Group) -> dict[str, dict] | None:
    """Every entry by run id, or None when this version has no table of the current format."""
    arr = _table(root)
    if arr is None:
        return None
    out: dict[str, dict] = {}
    for text in np.asarray(arr[:]).tolist():
        if text:
            out.update(json.loads(text))
    return out


def scan(root: zarr.Group, run_ids: Iterable[str] | None = None) -> dict[str, dict]:
    """Entries made from the run groups themselves (all runs when `run_ids` is None)."""
    ids = layout.run_ids(root) if run_ids is None else run_ids
    return {rid: entry(layout.run_info(root, rid)) for rid in ids}


def changed_runs(paths: Iterable[str]) -> set[str]:
    """The run ids under a commit's changed paths (`/runs/<id>/...`)."""
    out = set()
    for p in paths:
        parts = p.strip("/").split("/")
        if len(parts) >= 2 and parts[0] == "runs":
            out.add(parts[1])
    return out


def refresh_changed(root: zarr.Group, paths: Iterable[str]) -> None:
    """Refresh the entries of the runs under a commit's changed `paths` (nothing when none is)."""
    runs = changed_runs(paths)
    if runs:
        refresh(root, runs)


def refresh(root: zarr.Group, run_ids: Iterable[str]) -> None:
    """Bring the entries of `run_ids` up to date with their groups (a run without a
    group leaves the table); build the whole table when there is none."""
    arr = _table(root)
    if arr is None:
        _build(root)
        return
    by_bucket: dict[int, list[str]] = {}
    for rid in run_ids:
        by_bucket.setdefault(bucket(rid), []).append(rid)
    for b, ids in sorted(by_bucket.items()):
        text = str(np.asarray(arr[b]))
        entries = json.loads(text) if text else {}
        for rid in ids:
            if layout.has_run(root, rid):
                entries[rid] = entry(layout.run_info(root, rid))
            else:
                entries.pop(rid, None)
        arr[b] = dumps(dict(sorted(entries.items())))


def _build(root: zarr.Group) -> None:
    """Write the table of every run (an archive made before it, or of another format)."""
    buckets: list[dict] = [{} for _ in range(N_BUCKETS)]
    for rid, e in scan(root).items():
        buckets[bucket(rid)][rid] = e
    g = root.require_group(GROUP)
    g.attrs["format"] = FORMAT
    arr = g.create_array("entries", shape=(N_BUCKETS,), dtype=str, chunks=(1,), fill_value="",
                         dimension_names=["bucket"], overwrite=True)
    arr[:] = np.array([dumps(b) if b else "" for b in buckets], dtype=object)
