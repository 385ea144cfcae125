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
from typing import TYPE_CHECKING, Any, Iterable

import numpy as np
import zarr

from ..definitions import MEASURE_VARS
from ..errors import NotFoundError
from .nodes import ArrayJob, array_job, write_tree

if TYPE_CHECKING:
    from ..inputs.video import VideoInfo

RAW_CHUNK = 8 << 20


def runs_group(root: zarr.Group) -> zarr.Group:
    return root["runs"] if "runs" in root else root.require_group("runs")


def run_ids(root: zarr.Group) -> list[str]:
    if "runs" not in root:
        return []
    return sorted(root["runs"].group_keys())


def no_run(root: zarr.Group, run_id: str, where: str = "in the archive") -> NotFoundError:
    """The error for an unknown run id, naming the closest ids the archive has (a typo is the usual cause)."""
    import difflib

    close = difflib.get_close_matches(run_id, run_ids(root), n=3, cutoff=0.6)
    hint = f"; did you mean {' or '.join(repr(c) for c in close)}?" if close else " (`heaparchive runs` lists them)"
    return NotFoundError(f"no run {run_id!r} {where}{hint}")


def run_group(root: zarr.Group, run_id: str) -> zarr.Group:
    try:
        return root[f"runs/{run_id}"]
    except KeyError:
        raise no_run(root, run_id) from None


def has_run(root: zarr.Group, run_id: str) -> bool:
    return f"runs/{run_id}" in root


def sha_index(root: zarr.Group) -> dict[str, str]:
    return dict(root.attrs.get("sha256_index", {}))


def _array(group: zarr.Group, name: str, data: np.ndarray, dims: tuple[str, ...], **kw) -> None:
    """Create the array `name` in `group` holding `data` (see `nodes.array_job` for the keywords)."""
    write_tree(group, {}, [array_job(name, data, dims, **kw)])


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
                     depth_bits=int(v.get("depth_bits", 0)),  # 0: not stored by earlier ingests
                     dataset=str(v.get("dataset", "")))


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


def _events_arrays(events: dict) -> list[ArrayJob]:
    """The event catalog's arrays, under events/."""
    jobs = []
    for name, (dims, data, units, long_name) in events.items():
        extra = {"flag_values": [-1, 0, 1], "flag_meanings": "unknown reaches_toe partial"} \
            if np.asarray(data).dtype.kind == "i" else {}
        data = np.asarray(data)
        jobs.append(array_job(f"events/{name}", data, dims, units=units, long_name=long_name,
                              chunks=(max(1, data.shape[0]),), **extra))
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
    groups: dict[str, dict] = {}
    jobs: list[ArrayJob] = []
    if series is not None:
        if events is not None:
            groups["events"] = {}
            jobs += _events_arrays(events)
        elif "events" in p:
            del p["events"]
    for stage, content in (("measure", measure), ("series", series)):
        if content is None:
            continue
        groups[stage] = {}
        if stage == "measure":
            content = {**frame_coordinate(g, content), **content}
            if measure_attrs:
                groups[stage] = json.loads(json.dumps(measure_attrs, allow_nan=False))
        for name, (dims, data, units, long_name) in {**coords.get(stage, {}), **content}.items():
            chunks = None
            if not hasattr(data, "read_block"):
                data = np.asarray(data)
            if data.ndim == 2:
                chunks = (min(256, max(1, data.shape[0])), data.shape[1])
            elif data.ndim == 1 and data.shape[0] > 65536:
                chunks = (65536,)
            jobs.append(array_job(f"{stage}/{name}", data, dims, units=units, long_name=long_name, chunks=chunks))
    write_tree(p, groups, jobs)
    p.update_attributes(json.loads(json.dumps({"summary": summary, "provenance": provenance}, allow_nan=False)))
