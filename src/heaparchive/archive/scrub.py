"""`heaparchive check`: a scrub of the archive, as a backup tool's check reads a backup.

Fast (the default): every tag and branch resolves and its root opens; on a local archive each
manifest file of the tip and of every tagged snapshot is there at its recorded size; every run
of the tip has its records, raw inputs of the size and sha256 recorded at ingest, a frame index
of its frame count, and product arrays whose chunks the manifests list; the catalog table says
what the runs say. Deep (`deep=True`): the raw inputs re-hashed byte by byte against their ingest
sha256 and every chunk of every product array read and decoded.

The damage is reported run by run, with how to restore (`RESTORE`). Older snapshots are checked
only through the tags that name them: their raw chunks are those of the tip where the run is the same.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass, field
from typing import Callable

import numpy as np
import zarr

from . import catalog, layout

RESTORE = ("to restore: copy the archive folder back from a backup made before the damage; or re-ingest "
           "each damaged run's original file with `heaparchive ingest VIDEO --meta META.json --repair` "
           "(the sha256 finds its run and the stored copy is rewritten), then `heaparchive process RUN --force`")

Progress = Callable[[int, int], None]


@dataclass
class CheckResult:
    deep: bool
    snapshot: str
    runs_checked: int = 0
    bytes_read: int = 0
    damaged: dict[str, list[str]] = field(default_factory=dict)  # run id -> what is damaged
    problems: list[str] = field(default_factory=list)            # damage outside any one run

    @property
    def ok(self) -> bool:
        return not self.damaged and not self.problems

    def to_dict(self) -> dict:
        return {"ok": self.ok, "deep": self.deep, "snapshot": self.snapshot, "runs_checked": self.runs_checked,
                "bytes_read": self.bytes_read,
                "damaged": [{"run_id": r, "problems": p} for r, p in sorted(self.damaged.items())],
                "problems": self.problems, "restore": None if self.ok else RESTORE}


def _short(e: BaseException) -> str:
    for line in str(e).splitlines():
        line = line.strip(" |x`-")
        if line:
            return f"{type(e).__name__}: {line[:160]}"
    return type(e).__name__


def _refs(arch, res: CheckResult) -> None:
    """Every branch and tag resolves and its root group opens; a local archive's manifests are whole."""
    repo = arch._repo
    refs = [("branch", b) for b in sorted(repo.list_branches())] + [("tag", t) for t in sorted(repo.list_tags())]
    for kind, name in refs:
        try:
            view = arch.read(name)
            list(view.root.group_keys())
            _manifests(arch, view.snapshot, res)
        except Exception as e:  # noqa: BLE001 - any failure to read a ref is the finding
            res.problems.append(f"{kind} {name}: cannot be read ({_short(e)})")


def _manifests(arch, snapshot: str, res: CheckResult) -> None:
    if arch.location.local is None:
        return
    doc = json.loads(arch._repo.inspect_snapshot(snapshot))
    for m in doc.get("manifests", []):
        p = arch.location.repo_path / "manifests" / m["id"]
        size = p.stat().st_size if p.is_file() else None
        if size != m["size_bytes"]:
            what = "missing" if size is None else f"{size} bytes, {m['size_bytes']} recorded"
            res.problems.append(f"snapshot {snapshot}: manifest {m['id']} {what}")


def _stored_chunks(arr: zarr.Array) -> int:
    """Bytes of the chunks the manifests list for `arr` (read from the manifests, not the chunks)."""
    from zarr.core.sync import sync

    store, base = arr.store_path.store, arr.store_path.path
    grid = [range(-(-n // c)) for n, c in zip(arr.shape, arr.chunks)] if arr.ndim else []
    from itertools import product

    total = 0
    for coords in product(*grid) if grid else [()]:
        key = f"{base}/{arr.metadata.encode_chunk_key(coords)}"
        try:
            total += sync(store.getsize(key))
        except FileNotFoundError:
            continue  # a chunk of fill values, not stored
    return total


def _hash_raw(arr: zarr.Array, res: CheckResult, progress: Progress | None, total: int) -> hashlib._Hash:
    h = hashlib.sha256()
    for piece in layout.read_bytes(arr):
        h.update(piece)
        res.bytes_read += len(piece)
        if progress:
            progress(res.bytes_read, total)
    return h


def _frames_digest(raw: zarr.Group, res: CheckResult, progress: Progress | None, total: int) -> str:
    """A frame folder's sha256 as `inputs.video.sha256_of` takes it (name, size, bytes of each file)."""
    arr, names = raw["frames"], list(raw["frames"].attrs.get("names") or [])
    offsets = np.asarray(raw["frame_offsets"][:], dtype=np.int64)
    h = hashlib.sha256()
    for i, name in enumerate(names):
        a, b = int(offsets[i]), int(offsets[i + 1])
        h.update(name.encode() + b"\0")
        h.update((b - a).to_bytes(8, "little"))
        for s in range(a, b, layout.RAW_CHUNK):
            piece = np.asarray(arr[s:min(b, s + layout.RAW_CHUNK)]).tobytes()
            h.update(piece)
            res.bytes_read += len(piece)
            if progress:
                progress(res.bytes_read, total)
    return h.hexdigest()


def stored_digest(g: zarr.Group, res: CheckResult | None = None, progress: Progress | None = None,
                  total: int = 0) -> str:
    """The sha256 of a run's stored video (file or frame folder) as ingest takes it, read byte by byte."""
    res = res if res is not None else CheckResult(True, "")
    raw = g["raw"]
    return _hash_raw(raw["video"], res, progress, total).hexdigest() if "video" in raw else \
        _frames_digest(raw, res, progress, total)


def _raw(g: zarr.Group, deep: bool, res: CheckResult, progress: Progress | None, total: int) -> list[str]:
    ingest = dict(g.attrs.get("ingest", {}))
    raw = g["raw"]
    out = []
    name = "video" if "video" in raw else "frames"
    arr = raw[name]
    want = ingest.get("video_sha256")
    if arr.attrs.get("sha256") not in (None, want):
        out.append(f"raw/{name}: its recorded sha256 is not the ingest's")
    if _stored_chunks(arr) > arr.shape[0]:
        out.append(f"raw/{name}: its chunks hold more than its {arr.shape[0]} bytes")
    if name == "frames":
        offsets = np.asarray(raw["frame_offsets"][:])
        if offsets.size != len(arr.attrs.get("names") or []) + 1 or offsets[-1] != arr.shape[0]:
            out.append("raw/frame_offsets: do not match the stored frame bytes")
            return out
    if deep:
        got = stored_digest(g, res, progress, total)
        if got != want:
            out.append(f"raw/{name}: sha256 {got[:16]}... differs from the ingested {str(want)[:16]}...")
    if "rig_log" in raw:
        rig = raw["rig_log"]
        got = hashlib.sha256(b"".join(layout.read_bytes(rig))).hexdigest()
        res.bytes_read += rig.shape[0] if deep else 0
        if got != ingest.get("rig_log_sha256"):
            out.append("raw/rig_log: sha256 differs from the ingested")
    return out


def _arrays(g: zarr.Group, prefix: str = "") -> list[tuple[str, zarr.Array]]:
    out = [(f"{prefix}{k}", a) for k, a in g.arrays()]
    for k, sub in g.groups():
        out += _arrays(sub, f"{prefix}{k}/")
    return out


def _products(g: zarr.Group, deep: bool, res: CheckResult, progress: Progress | None, total: int) -> list[str]:
    """Every product array: its chunks listed (fast), or read and decoded (deep)."""
    out = []
    if "products" not in g:
        return out
    for path, arr in _arrays(g["products"], "products/"):
        try:
            _stored_chunks(arr)
            if deep:
                step = max(1, arr.chunks[0]) if arr.ndim else 1
                for i in range(0, arr.shape[0] if arr.ndim else 1, step):
                    block = arr[i:i + step] if arr.ndim else arr[...]
                    res.bytes_read += int(np.asarray(block).nbytes)
                if progress:
                    progress(res.bytes_read, total)
        except Exception as e:  # noqa: BLE001 - a chunk that does not read or decode is the finding
            out.append(f"{path}: {_short(e)}")
    return out


def _run(g: zarr.Group, rid: str, deep: bool, res: CheckResult, progress: Progress | None, total: int) -> list[str]:
    out = []
    attrs = dict(g.attrs)
    for key in ("metadata", "ingest", "video"):
        if key not in attrs:
            out.append(f"its {key} record is missing")
    if out:
        return out
    try:
        out += _raw(g, deep, res, progress, total)
    except Exception as e:  # noqa: BLE001
        out.append(f"raw: {_short(e)}")
    try:
        n = int(attrs["video"]["n_frames"])
        for k in ("t_video_s", "pts", "keyframe"):
            if g[f"video/{k}"].shape != (n,):
                out.append(f"video/{k}: {g[f'video/{k}'].shape[0]} entries for {n} frames")
            elif deep:
                g[f"video/{k}"][:]
    except Exception as e:  # noqa: BLE001
        out.append(f"video: {_short(e)}")
    return out + _products(g, deep, res, progress, total)


def _catalog(root: zarr.Group, ids: list[str], damaged: set[str], res: CheckResult) -> None:
    """The catalog table against the runs it describes (runs whose groups are damaged left out)."""
    stored = catalog.read(root)
    if stored is None:
        return  # an archive made before the table: readers scan the runs (nothing to compare)
    for rid in sorted(set(stored) - set(ids)):
        res.problems.append(f"catalog: lists run {rid}, which the archive does not hold")
    good = [r for r in ids if r not in damaged]
    fresh = catalog.scan(root, good)
    for rid in good:
        if rid not in stored:
            res.damaged.setdefault(rid, []).append("catalog: no entry for this run")
        elif catalog.public(stored[rid]) != catalog.public(fresh[rid]):
            res.damaged.setdefault(rid, []).append("catalog: its entry differs from the run's own records")


def check(arch, *, deep: bool = False, progress_factory: Callable[[int], Progress | None] | None = None) -> CheckResult:
    """Scrub the archive (see the module's docstring)."""
    view = arch.read()
    res = CheckResult(deep, view.snapshot)
    _refs(arch, res)
    root = view.root
    ids = layout.run_ids(root)
    total = 0
    if deep:
        for rid in ids:
            try:
                g = layout.run_group(root, rid)
                total += layout.video_bytes(g) + sum(int(a.nbytes) for _, a in _arrays(g["products"])) \
                    if "products" in g else layout.video_bytes(g)
            except Exception:  # noqa: BLE001 - counted as damaged below
                continue
    progress = progress_factory(total) if (deep and progress_factory) else None
    for rid in ids:
        try:
            found = _run(layout.run_group(root, rid), rid, deep, res, progress, total)
        except Exception as e:  # noqa: BLE001
            found = [f"cannot be read ({_short(e)})"]
        res.runs_checked += 1
        if found:
            res.damaged[rid] = found
    try:
        _catalog(root, ids, set(res.damaged), res)
    except Exception as e:  # noqa: BLE001
        res.problems.append(f"catalog: cannot be read ({_short(e)})")
    return res
