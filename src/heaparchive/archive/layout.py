"""The archive's group layout, and reading/writing runs in it (Zarr only).

    /                       attrs: heaparchive{layout_version}, sha256_index{sha: run_id}
    /runs/<run_id>          attrs: metadata, ingest{...}, video{...}
        raw/video           uint8 bytes of the video file, bit-exact   (files)
        raw/frames          uint8 bytes of all frame files, concatenated (frame folders)
        raw/frame_offsets   int64 (n+1,) byte offsets; names in raw attrs
        raw/rig_log         uint8 bytes of the rig log, bit-exact (when given)
        video/t_video_s     float64 (frame,) frame times on the video clock
        video/pts           int64 (frame,), video/keyframe bool (frame,)
        rig/t_s, rig/container_cm   float64 (row,); rig/event int16 codes (names in attrs)
        products/           attrs: summary{...}, provenance{stage: {...}}
            measure/        per-frame, video clock: t_video_s, area, X, theta, apex (frame,),
                            surface (frame, x) cm, wall_line (frame, y) uint8, x, y
            series/         contract series on t (s since t0): t, area, X, theta, apex, h
            events/         the avalanche catalog, one entry per avalanche (event,): t_s, plateau_start_s,
                            plateau_s, plateau_mass_s, dX_cm, theta_*_deg, *_speed_cm_s, avalanche_s (NaN:
                            not measurable), partial int8 (1/0, -1 unknown); written with the series
Every product array carries `units` and `long_name` and zarr dimension_names,
so `xarray.open_zarr(store, group=...)` opens each product group as a Dataset.
The full description (files beside the repository, provenance, commits, how
writes stay whole): docs/archive-layout.md.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Iterable

import numpy as np
import zarr

from ..definitions import MEASURE_VARS
from ..errors import NotFoundError

if TYPE_CHECKING:
    from ..inputs.video import VideoInfo

RAW_CHUNK = 8 << 20


def runs_group(root: zarr.Group) -> zarr.Group:
    return root["runs"] if "runs" in root else root.require_group("runs")


def run_ids(root: zarr.Group) -> list[str]:
    if "runs" not in root:
        return []
    return sorted(root["runs"].group_keys())


def run_group(root: zarr.Group, run_id: str) -> zarr.Group:
    try:
        return root[f"runs/{run_id}"]
    except KeyError:
        raise NotFoundError(f"no run {run_id!r} in the archive") from None


def has_run(root: zarr.Group, run_id: str) -> bool:
    return f"runs/{run_id}" in root


def sha_index(root: zarr.Group) -> dict[str, str]:
    return dict(root.attrs.get("sha256_index", {}))


@dataclass(frozen=True)
class _ArrayJob:
    """One array to create and fill: its group, name, data (an array, or rows on disk:
    `pipeline.spill.RowFile`, copied block by block) and `create_array`'s arguments."""

    group: zarr.Group
    name: str
    data: Any
    create: dict


def _job(group: zarr.Group, name: str, data, dims: tuple[str, ...], *, units: str | None = None,
         long_name: str | None = None, chunks: tuple[int, ...] | None = None, compress: bool = True,
         **attrs) -> _ArrayJob:
    if not hasattr(data, "read_block"):
        data = np.asarray(data)
    meta = {k: v for k, v in {"units": units, "long_name": long_name, **attrs}.items() if v is not None}
    kw: dict[str, Any] = dict(shape=data.shape, dtype=data.dtype, chunks=chunks or data.shape or (1,),
                              dimension_names=list(dims), overwrite=True, attributes=meta or None)
    if not compress:
        kw["compressors"] = None
    return _ArrayJob(group, name, data, kw)


async def _fill(job: _ArrayJob) -> None:
    # zarr's Group keeps its AsyncGroup as `_async_group`: opening it anew (zarr.api.asynchronous) would read
    # the group's metadata once more for every array
    arr = await job.group._async_group.create_array(job.name, **job.create)
    data = job.data
    if hasattr(data, "read_block"):
        step = arr.chunks[0] * max(1, 4096 // max(1, arr.chunks[0]))
        for r0 in range(0, data.shape[0], step):
            await arr.setitem(slice(r0, r0 + step), data.read_block(r0, r0 + step))
    elif data.size:
        await arr.setitem(Ellipsis, data)


def _write_arrays(jobs: list[_ArrayJob]) -> None:
    """Create and fill the arrays all at once on zarr's event loop: each `create_array` and write
    is a round trip to the store, which one after the other cost about 4-8 ms an array (a run's
    products are some 30 arrays; docs/benchmarks.md)."""
    import asyncio

    from zarr.core.sync import sync

    async def every() -> None:
        await asyncio.gather(*(_fill(j) for j in jobs))

    if jobs:
        sync(every())


def _array(group: zarr.Group, name: str, data: np.ndarray, dims: tuple[str, ...], **kw) -> zarr.Array:
    """Create the array `name` in `group` holding `data` (see `_job` for the keywords)."""
    _write_arrays([_job(group, name, data, dims, **kw)])
    return group[name]


def write_bytes(group: zarr.Group, name: str, chunks_iter: Iterable[bytes], size: int, **attrs) -> None:
    """Store a byte stream bit-exact as a 1-D uint8 array (uncompressed: videos already are).

    The pieces are gathered into whole chunks before they are written: a write
    into part of a chunk reads the chunk back and rewrites all of it, which makes
    many small pieces (the files of a frame folder) slow to store (docs/benchmarks.md,
    "Notes moved from the code")."""
    chunk = min(RAW_CHUNK, max(size, 1))
    arr = group.create_array(name, shape=(size,), dtype="uint8", chunks=(chunk,),
                             compressors=None, dimension_names=["byte"], overwrite=True)
    pos = 0
    buf = bytearray()

    def flush(n: int) -> None:
        nonlocal pos
        if pos + n > size:
            raise OSError(f"{name}: more than the {size} bytes expected")
        arr[pos:pos + n] = np.frombuffer(bytes(buf[:n]), np.uint8)
        del buf[:n]
        pos += n

    for piece in chunks_iter:
        buf += piece
        if len(buf) >= chunk:
            flush(len(buf) // chunk * chunk)
    if buf:
        flush(len(buf))
    if pos != size:
        raise OSError(f"{name}: wrote {pos} bytes, expected {size}")
    arr.attrs.update(attrs)


def read_bytes(arr: zarr.Array, chunk: int = RAW_CHUNK) -> Iterable[bytes]:
    n = arr.shape[0]
    for i in range(0, n, chunk):
        yield np.asarray(arr[i:min(n, i + chunk)]).tobytes()


def write_run_inputs(root: zarr.Group, run_id: str, *, meta: dict, ingest: dict, video: dict,
                     t_video_s: np.ndarray, pts: np.ndarray, keyframe: np.ndarray,
                     raw_writer, rig: Any | None, rig_bytes: bytes | None) -> zarr.Group:
    """Create /runs/<run_id> with raw inputs, the frame index, the parsed rig log; update the index."""
    g = runs_group(root).create_group(run_id)
    g.attrs.update({"metadata": meta, "ingest": ingest, "video": video})
    raw = g.create_group("raw")
    raw_writer(raw)
    v = g.create_group("video")
    _array(v, "t_video_s", t_video_s.astype(np.float64), ("frame",), units="s", long_name="frame time on the video clock")
    _array(v, "pts", pts.astype(np.int64), ("frame",), long_name="presentation timestamp")
    _array(v, "keyframe", keyframe.astype(bool), ("frame",), long_name="frame is a seek point")
    if rig is not None:
        write_rig(g, rig, rig_bytes, sha256=ingest["rig_log_sha256"], filename=ingest.get("rig_log_name"))
    index = sha_index(root)
    index[ingest["video_sha256"]] = run_id
    root.attrs["sha256_index"] = index
    return g


def write_rig(g: zarr.Group, rig: Any, rig_bytes: bytes, *, sha256: str, filename: str | None) -> None:
    """A run's rig log: its bytes bit-exact (raw/rig_log) and parsed (rig/), replacing any stored one."""
    write_bytes(g.require_group("raw"), "rig_log", [rig_bytes], len(rig_bytes), sha256=sha256, filename=filename)
    r = g.create_group("rig", overwrite=True)
    names = sorted(set(rig.event))
    codes = np.array([names.index(e) for e in rig.event], dtype=np.int16)
    _array(r, "t_s", rig.t_s, ("row",), units="s", long_name="time on the video clock")
    _array(r, "container_cm", rig.container_cm, ("row",), units="cm", long_name="container outlet height above the floor")
    _array(r, "event", codes, ("row",), long_name="event code", flag_values=list(range(len(names))), flag_meanings=names)
    if rig.extra:
        r.attrs["extra_columns"] = {k: list(v) for k, v in rig.extra.items()}


def video_bytes(g: zarr.Group) -> int:
    """Bytes of a run's stored video: the file (raw/video), or a frame folder's files together
    (raw/frames), as its ingest record says."""
    kind = dict(g.attrs["ingest"]).get("video_kind", "file")
    return int(g["raw"]["video" if kind == "file" else "frames"].shape[0])


def video_info(g: zarr.Group) -> VideoInfo:
    """The probed description of a run's video (`inputs.video.VideoInfo`) from its group."""
    from ..inputs.video import VideoInfo

    v = dict(g.attrs["video"])
    return VideoInfo(v["kind"], int(v["n_frames"]), int(v["width"]), int(v["height"]), float(v["fps"]),
                     v["fps_source"], v["codec"], np.asarray(g["video/t_video_s"][:]),
                     np.asarray(g["video/pts"][:]), np.asarray(g["video/keyframe"][:]),
                     depth_bits=int(v.get("depth_bits", 0)))  # 0: not stored by earlier ingests


def read_rig(g: zarr.Group):
    """The parsed rig log of a run group, or None."""
    from ..inputs.riglog import RigLog

    if "rig" not in g:
        return None
    r = g["rig"]
    names = r["event"].attrs.get("flag_meanings", [])
    codes = np.asarray(r["event"][:])
    return RigLog(t_s=np.asarray(r["t_s"][:]), container_cm=np.asarray(r["container_cm"][:]),
                  event=tuple(names[c] for c in codes),
                  extra={k: tuple(v) for k, v in r.attrs.get("extra_columns", {}).items()})


def run_info(root: zarr.Group, run_id: str) -> dict:
    """Metadata, ingest and video attrs, and products summary/provenance of one run."""
    g = run_group(root, run_id)
    attrs = dict(g.attrs)
    prod = dict(g["products"].attrs) if "products" in g else {}
    return {"run_id": run_id, "metadata": attrs.get("metadata", {}), "ingest": attrs.get("ingest", {}),
            "video": attrs.get("video", {}), "summary": prod.get("summary"), "provenance": prod.get("provenance", {})}


def _events_jobs(p: zarr.Group, events: dict | None) -> list[_ArrayJob]:
    """The event catalog's arrays (its group made anew; none and no group when `events` is None)."""
    if "events" in p:
        del p["events"]
    if events is None:
        return []
    grp = p.create_group("events")
    jobs = []
    for name, (dims, data, units, long_name) in events.items():
        extra = {"flag_values": [-1, 0, 1], "flag_meanings": "unknown reaches_toe partial"} \
            if np.asarray(data).dtype.kind == "i" else {}
        data = np.asarray(data)
        jobs.append(_job(grp, name, data, dims, units=units, long_name=long_name, chunks=(max(1, data.shape[0]),),
                         **extra))
    return jobs


def read_events(g: zarr.Group) -> dict | None:
    """The stored event catalog of a run group as name -> array (None: not stored)."""
    if "products" not in g or "events" not in g["products"]:
        return None
    e = g["products/events"]
    return {k: np.asarray(e[k][...]) for k in e.array_keys()}


def frame_coordinate(g: zarr.Group, measure: dict) -> dict:
    """The `frame` coordinate of a measure group: each row's index in the run's video (0 = first frame),
    found from its frame time. {} when the measure has none to give (no t_video_s, or it is given)."""
    if "frame" in measure or "t_video_s" not in measure or "video" not in g:
        return {}
    t = np.asarray(measure["t_video_s"][1], np.float64)
    tv = np.asarray(g["video/t_video_s"][:], np.float64)
    idx = np.clip(np.searchsorted(tv, t), 0, max(tv.size - 1, 0))
    if tv.size == 0 or not np.array_equal(tv[idx], t):
        return {}  # not frames of this video (hand-made products): no index to give
    return {"frame": (MEASURE_VARS["frame"][0], idx.astype(np.int64), *MEASURE_VARS["frame"][1:])}


def write_products(g: zarr.Group, *, measure: dict | None, series: dict | None, summary: dict,
                   provenance: dict, coords: dict, measure_attrs: dict | None = None,
                   events: dict | None = None) -> None:
    """Replace the run's products. `measure`/`series`/`events` map name -> (dims, data, units, long_name);
    None keeps the existing group of that stage (its provenance entry is kept too). The event
    catalog belongs to the analysis: new series without `events` remove a stored catalog."""
    p = g.require_group("products")
    jobs = _events_jobs(p, events) if series is not None else []
    for stage, content in (("measure", measure), ("series", series)):
        if content is None:
            continue
        grp = p.create_group(stage, overwrite=True)
        if stage == "measure":
            content = {**frame_coordinate(g, content), **content}
        for name, (dims, data, units, long_name) in {**coords.get(stage, {}), **content}.items():
            chunks = None
            if not hasattr(data, "read_block"):
                data = np.asarray(data)
            if data.ndim == 2:
                chunks = (min(256, max(1, data.shape[0])), data.shape[1])
            elif data.ndim == 1 and data.shape[0] > 65536:
                chunks = (65536,)
            jobs.append(_job(grp, name, data, dims, units=units, long_name=long_name, chunks=chunks))
        if stage == "measure" and measure_attrs:
            grp.attrs.update(json.loads(json.dumps(measure_attrs, allow_nan=False)))
    _write_arrays(jobs)
    p.attrs["summary"] = json.loads(json.dumps(summary, allow_nan=False))
    p.attrs["provenance"] = json.loads(json.dumps(provenance, allow_nan=False))
