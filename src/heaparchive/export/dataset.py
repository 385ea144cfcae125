"""From the archive to xarray Datasets: the one place the export reads products.

`run_dataset` turns one processed run (a group of the archive layout, see
`heaparchive.archive.layout`) into a CF-1.10 Dataset:

    coordinates  t (t) s                     series time, 0 = first grains on the floor
                 t_video (t_video) s         frame time on the video clock (space-time fields)
                 xpos (xpos) cm, ypos (ypos) cm   distance from the closed wall along the floor /
                                             height above it (the archive's x and y: renamed
                                             because `x` and `X` would collide where case is
                                             ignored, e.g. a Zarr store on macOS or Windows)
    variables    area, X, theta, apex, h (t) and any other series of products/series
                 surface (t_video, xpos) cm (NaN beyond the toe), wall_line (t_video, ypos)
                                             when the run has them
                 t_s, plateau_s, ..., partial (event)   the avalanche catalog, when the run has one
                 F_in_cm2_s, X_c_cm, ... ()  the summary numbers as scalars (NaN = missing), each of
                                             X_c_cm, t_c_s, theta_s_deg, F_in_cm2_s, h_cm with its
                                             <key>_stderr (named by its `ancillary_variables`)
    attributes   Conventions, title, source, history, references, comment, run_id,
                 mode, regime, quality (ok | suspect | unknown), quality_flags (names,
                 space-separated), metadata_* (flattened), metadata_json / summary_json /
                 provenance_json (lossless JSON), archive_snapshot, archive_tag

`summary_dataset` makes the one-row-per-run table from run Datasets alone.
The writers (`fmt_*`) take these Datasets and know nothing of the archive.
"""

from __future__ import annotations

import json
from dataclasses import dataclass

import numpy as np
import xarray as xr

from .. import __version__
from ..archive import layout
from ..definitions import EVENT_VARS, SERIES_VARS, SUMMARY_VARS
from ..errors import ArchiveError, NotFoundError
from ..archive.query import STDERR_KEYS
from . import cf

#: Space-time fields taken from products/measure (with their coordinates).
SPACETIME_VARS = ("surface", "wall_line")
FRAME_DIM = "frame"           # dimension name in the archive's measure group
VIDEO_TIME = "t_video"        # its name in the export
#: Archive names -> export names of the space-time coordinates.
POSITION = {"x": "xpos", "y": "ypos"}
#: Standard errors of the summary numbers that have one: name -> (its value's name, unit, long_name).
STDERR_VARS = {f"{k}_stderr": (k, SUMMARY_VARS[k][0], f"standard error of {k}: {SUMMARY_VARS[k][1]}")
               for k in STDERR_KEYS}


def _numbers() -> tuple[str, ...]:
    out: list[str] = []
    for k in SUMMARY_VARS:
        if k != "regime":
            out += [k, f"{k}_stderr"] if k in STDERR_KEYS else [k]
    return tuple(out)


#: Summary numbers exported as scalar variables, in this order (each stderr after its value).
SUMMARY_NUMBERS = _numbers()
INT_SUMMARY = ("n_avalanches",)
#: Text columns of the summary table (global attributes of a run Dataset).
SUMMARY_TEXT = ("run_id", "date", "mode", "material", "regime", "quality", "quality_flags", "pipeline",
                "code_version", "input_sha256")
#: `quality` of a run processed before the self-checks existed.
QUALITY_UNKNOWN = "unknown"

COORD_ATTRS = {
    "t": ("s", SERIES_VARS["t"][1]),
    VIDEO_TIME: ("s", "frame time on the video clock (0 = first video frame)"),
    "xpos": ("cm", "distance from the inner face of the closed wall along the cell floor"),
    "ypos": ("cm", "height above the cell floor"),
}


@dataclass(frozen=True)
class Context:
    """Where the exported data came from, written into every file."""

    snapshot: str
    tags: tuple[str, ...] = ()
    history: str = ""
    archive: str | None = None


def not_processed_reason(root, run_id: str) -> str | None:
    """None when the run has products to export, else why not (one phrase)."""
    if not layout.has_run(root, run_id):
        return "not in the archive"
    g = layout.run_group(root, run_id)
    if "products" not in g:
        return "not processed yet"
    p = g["products"]
    if not p.attrs.get("summary"):
        return "not processed yet (no summary)"
    if "series" not in p or "t" not in p["series"]:
        return "not processed yet (no products/series)"
    return None


def _dims(arr) -> tuple[str, ...]:
    names = getattr(arr.metadata, "dimension_names", None)
    if names and all(names):
        return tuple(names)
    return tuple(f"dim_{i}" for i in range(arr.ndim))


def _variable(arr, name: str, rename: dict[str, str] | None = None, defaults: tuple[str, str] | None = None):
    dims = tuple((rename or {}).get(d, d) for d in _dims(arr))
    attrs = {k: cf.attr_value(v) for k, v in dict(arr.attrs).items() if k not in ("_FillValue",)}
    attrs = {k: v for k, v in attrs.items() if v is not None}
    d_units, d_long = defaults or (None, None)
    attrs.setdefault("long_name", d_long or name)
    if "units" not in attrs and "flag_values" not in attrs:
        attrs["units"] = d_units or "1"
    return xr.Variable(dims, np.asarray(arr[...]), attrs)


def _global_attrs(run_id: str, info: dict, summary: dict, prov: dict, ctx: Context) -> dict:
    meta = info["metadata"] or {}
    feed = meta.get("feed", {}) or {}
    material = (meta.get("material") or {}).get("name")
    quality = summary.get("quality") or {}
    attrs = {
        "Conventions": cf.CONVENTIONS,
        "title": f"Growing granular heap in a Hele-Shaw cell: run {run_id}",
        "source": (f"side-view video {info['ingest'].get('video_name')} (sha256 {info['ingest'].get('video_sha256')}) "
                   f"measured by heaparchive {prov.get('code_version', '?')} with pipeline {prov.get('pipeline', '?')}"),
        "history": ctx.history,
        "references": cf.REFERENCE,
        "comment": ("t = 0 is when the first grains touched the cell floor; the video time of that instant is "
                    "t0_video_s. Missing values are NaN (_FillValue NaN) or -1 for counts. "
                    "metadata_json, summary_json and provenance_json are lossless JSON copies."),
        "institution": meta.get("institution"),
        "run_id": run_id, "date": meta.get("date"), "mode": feed.get("mode"), "material": material,
        "regime": summary.get("regime"), "operator": meta.get("operator"),
        "quality": quality.get("status") or QUALITY_UNKNOWN,
        "quality_flags": " ".join(f.get("name", "?") for f in quality.get("flags") or []),
        "pipeline": prov.get("pipeline"), "pipeline_sha256": prov.get("pipeline_sha256"),
        "code_version": prov.get("code_version"), "input_sha256": info["ingest"].get("video_sha256"),
        "input_snapshot": prov.get("input_snapshot"),
        "archive_snapshot": ctx.snapshot, "archive_tag": ", ".join(ctx.tags) or None,
        "export_code_version": __version__,
    }
    attrs = {k: cf.attr_value(v) for k, v in attrs.items()}
    attrs = {k: v for k, v in attrs.items() if v is not None}
    cf.flatten_attrs("metadata", meta, attrs)
    attrs["metadata_json"] = cf.dumps(meta)
    attrs["summary_json"] = cf.dumps(summary)
    attrs["provenance_json"] = cf.dumps(prov)
    attrs["video_json"] = cf.dumps(info.get("video") or {})
    return attrs


def run_dataset(root, run_id: str, ctx: Context) -> xr.Dataset:
    """One processed run as a CF Dataset (see the module docstring). Raises NotFoundError."""
    why = not_processed_reason(root, run_id)
    if why is not None:
        raise NotFoundError(f"run {run_id!r} cannot be exported: {why}")
    g = layout.run_group(root, run_id)
    info = layout.run_info(root, run_id)
    summary, prov = dict(info["summary"] or {}), dict(info["provenance"] or {})
    variables: dict[str, xr.Variable] = {}

    series = g["products/series"]
    for name in sorted(series.array_keys(), key=lambda n: (n != "t", list(SERIES_VARS).index(n)
                                                           if n in SERIES_VARS else 99, n)):
        variables[name] = _variable(series[name], name, defaults=SERIES_VARS.get(name))

    if "measure" in g["products"]:
        variables.update(_spacetime_variables(g["products/measure"]))

    for c, (units, long_name) in COORD_ATTRS.items():
        if c in variables:
            variables[c].attrs["units"] = variables[c].attrs.get("units") or units
            variables[c].attrs["long_name"] = long_name if c != "t" else variables[c].attrs.get("long_name", long_name)
            for k in ("axis", "standard_name"):
                variables[c].attrs.pop(k, None)

    for name in SUMMARY_NUMBERS:
        variables[name] = number_variable(name, [summary_value(summary, name)], ())

    variables.update(event_variables(g))
    coords = {k: variables.pop(k) for k in ("t", VIDEO_TIME, *POSITION.values()) if k in variables}
    _check_case(run_id, [*coords, *variables])
    ds = xr.Dataset(variables, coords=coords)
    ds.attrs = _global_attrs(run_id, info, summary, prov, ctx)
    return ds


#: The dimension of the event catalog in a run Dataset (one entry per avalanche).
EVENT_DIM = "event"


def event_variables(g) -> dict[str, xr.Variable]:
    """The run's avalanche catalog (products/events) as variables on the `event`
    dimension: floats with NaN where not measurable; `partial` int8 with CF flags."""
    cols = layout.read_events(g)
    if cols is None:
        return {}
    out = {}
    order = list(EVENT_VARS)
    for name in sorted(cols, key=lambda n: (order.index(n) if n in order else len(order), n)):
        data = cols[name]
        units, long_name = EVENT_VARS.get(name, ("1", name))
        if name == "partial":
            attrs = {"long_name": long_name, "flag_values": np.array([-1, 0, 1], np.int8),
                     "flag_meanings": "unknown reaches_toe partial"}
            out[name] = xr.Variable((EVENT_DIM,), np.asarray(data, np.int8), attrs)
        else:
            out[name] = xr.Variable((EVENT_DIM,), np.asarray(data, np.float64), {"units": units, "long_name": long_name})
    return out


def _spacetime_variables(m) -> dict[str, xr.Variable]:
    """The space-time fields of a measure group and their coordinates, on (t_video, xpos|ypos).
    `surface` is NaN beyond the toe (xpos > X of its frame) and where the frame has no X:
    there is no heap surface there (the archive stores the floor, 0.0)."""
    present = [v for v in SPACETIME_VARS if v in m]
    if not present:
        return {}
    rename = {FRAME_DIM: VIDEO_TIME, **POSITION}
    out = {name: _variable(m[name], name, rename) for name in present}
    needed = {d for name in present for d in out[name].dims}
    if VIDEO_TIME in needed and "t_video_s" in m:
        out[VIDEO_TIME] = _variable(m["t_video_s"], VIDEO_TIME, rename)
    for c, new in POSITION.items():
        if new in needed and c in m:
            out[new] = _variable(m[c], new, rename)
    if "surface" in out and "X" in m and "x" in m:
        toe = np.asarray(m["X"][...], np.float64)
        beyond = ~(np.asarray(m["x"][...], np.float64)[None, :] <= toe[:, None])  # NaN X: no heap in that frame
        data = np.array(out["surface"].values, copy=True)
        data[beyond] = np.nan
        out["surface"] = out["surface"].copy(data=data)
    return out


def summary_value(summary: dict, name: str):
    """A summary number; a stderr is missing where its value is (CONTRACT.md)."""
    if name in STDERR_VARS and summary.get(STDERR_VARS[name][0]) is None:
        return None
    return summary.get(name)


def number_variable(name: str, values: list, dims: tuple[str, ...]) -> xr.Variable:
    """A summary number (or its stderr) as a CF variable: float64 with NaN for missing, or for a count
    int32 that always declares `_FillValue = -1` (so every file of a kind has the same schema)."""
    units, long_name = STDERR_VARS[name][1:] if name in STDERR_VARS else SUMMARY_VARS[name]
    attrs = {"units": units or "1", "long_name": long_name}
    if name in INT_SUMMARY:
        data = np.array([cf.INT_FILL if v is None or v == cf.INT_FILL else int(v) for v in values], np.int32)
        var = xr.Variable(dims, data.reshape(()) if not dims else data, attrs)
        var.encoding["_FillValue"] = cf.INT_FILL
        return var
    data = np.array([np.nan if v is None else float(v) for v in values], np.float64)
    if name in SUMMARY_VARS and f"{name}_stderr" in STDERR_VARS:
        attrs["ancillary_variables"] = f"{name}_stderr"
    return xr.Variable(dims, data.reshape(()) if not dims else data, attrs)


def _check_case(run_id: str, names: list[str]) -> None:
    seen: dict[str, str] = {}
    for n in names:
        if n.lower() in seen:
            raise ArchiveError(f"run {run_id!r}: products {seen[n.lower()]!r} and {n!r} differ only in case; "
                               "they cannot be exported side by side")
        seen[n.lower()] = n


def run_json(ds: xr.Dataset) -> dict:
    """Metadata, summary and provenance of a run Dataset as plain JSON (for sidecars)."""
    a = ds.attrs
    return {"run_id": a.get("run_id"), "metadata": json.loads(a.get("metadata_json", "{}")),
            "summary": json.loads(a.get("summary_json", "{}")),
            "provenance": json.loads(a.get("provenance_json", "{}")),
            "video": json.loads(a.get("video_json", "{}"))}


def summary_dataset(runs: list[xr.Dataset], ctx: Context) -> xr.Dataset:
    """One row per run (dimension `run`), from run Datasets only."""
    n = len(runs)
    variables: dict[str, xr.Variable] = {}
    for name in SUMMARY_TEXT:
        if name == "run_id":
            continue
        variables[name] = xr.Variable(("run",), np.array([str(r.attrs.get(name, "")) for r in runs], dtype=object),
                                      {"long_name": _TEXT_LONG_NAMES[name]})
    for name in SUMMARY_NUMBERS:
        vals = [r[name].values.item() if name in r else None for r in runs]
        variables[name] = number_variable(name, vals, ("run",))
    run_ids = xr.Variable(("run",), np.array([str(r.attrs["run_id"]) for r in runs], dtype=object),
                          {"long_name": "run identifier (file runs/<run_id>.* holds its series)"})
    ds = xr.Dataset(variables, coords={"run_id": run_ids})
    attrs = {
        "Conventions": cf.CONVENTIONS,
        "title": f"Growing granular heaps in a Hele-Shaw cell: summary of {n} run{'s' if n != 1 else ''}",
        "source": f"heaparchive {__version__} export of archive snapshot {ctx.snapshot}",
        "history": ctx.history, "references": cf.REFERENCE,
        "comment": "one row per run; missing values are NaN (_FillValue NaN) or -1 for counts",
        "archive_snapshot": ctx.snapshot, "archive_tag": ", ".join(ctx.tags) or None,
        "export_code_version": __version__,
    }
    institutions = {r.attrs.get("institution") for r in runs}
    if len(institutions) == 1:
        attrs["institution"] = institutions.pop()
    ds.attrs = {k: v for k, v in attrs.items() if v is not None}
    return ds


_TEXT_LONG_NAMES = {
    "date": "date of the run (ISO 8601)", "mode": "feed mode: fixed (h kept constant) or variable (h0 fixed)",
    "material": "granular material", "regime": SUMMARY_VARS["regime"][1],
    "quality": "self-checks of the run: ok, suspect (a check failed) or unknown (processed before the checks)",
    "quality_flags": "names of the failed self-checks, space-separated (docs/definitions.md)",
    "pipeline": "pipeline that computed the products", "code_version": "heaparchive version that computed them",
    "input_sha256": "sha256 of the raw video (or frame folder)",
}
