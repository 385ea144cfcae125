"""CSV writer: a run Dataset's series -> `<run>.csv` + `<run>.json`, its avalanche catalog ->
`<run>_events.csv`; summary -> `summary.csv`.

Knows nothing of the archive. Values are written with Python's shortest
round-trip repr, so parsing them gives the stored float64 exactly; a missing
value is an empty cell. Units are not in the CSV (the header keeps the
contract's names); the JSON sidecar holds each column's units and long_name,
and the run's metadata, summary and provenance. Only variables on the series
time `t` go to the CSV: the space-time fields (surface, wall_line) are in the
NetCDF and Zarr formats only.
"""

from __future__ import annotations

import csv
import math
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from .._json import dumps
from .writer import Writer

if TYPE_CHECKING:
    import xarray as xr

SUFFIX = ".csv"
SIDECAR_SUFFIX = ".json"
EVENTS_SUFFIX = "_events.csv"


def _cell(v) -> str:
    if v is None:
        return ""
    if isinstance(v, (float, np.floating)):
        return "" if math.isnan(v) else repr(float(v))
    if isinstance(v, (np.integer,)):
        return str(int(v))
    return str(v)


def _columns(ds: xr.Dataset, dim: str) -> list[str]:
    cols = [dim] if dim in ds.variables else []
    cols += [n for n, v in ds.variables.items() if n != dim and v.dims == (dim,)]
    return cols


def _write_table(path: Path, cols: list[str], data: dict[str, np.ndarray]) -> None:
    n = len(next(iter(data.values()))) if data else 0
    with open(path, "w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh, lineterminator="\n")
        w.writerow(cols)
        for i in range(n):
            w.writerow([_cell(data[c][i]) for c in cols])


def column_info(ds: xr.Dataset, cols: list[str]) -> dict:
    return {c: {k: ds[c].attrs[k] for k in ("units", "long_name") if k in ds[c].attrs} for c in cols}


def write_series_csv(ds: xr.Dataset, path: str | Path) -> tuple[Path, Path, Path]:
    """The series on `t` as CSV, a JSON sidecar (same stem, .json) describing it, and the
    avalanche catalog beside them."""
    from .dataset import run_json

    path = Path(path)
    cols = _columns(ds, "t")
    _write_table(path, cols, {c: ds[c].values for c in cols})
    side = path.with_suffix(SIDECAR_SUFFIX)
    doc = {"file": path.name, "columns": column_info(ds, cols),
           "missing_values": "empty cell", **run_json(ds),
           "attributes": {k: v for k, v in ds.attrs.items() if not k.endswith("_json") and not k.startswith("metadata_")}}
    side.write_text(dumps(doc, indent=2, sort_keys=False) + "\n", encoding="utf-8")
    return path, side, write_events_csv(ds, path.with_name(path.stem + EVENTS_SUFFIX))


def write_events_csv(ds: xr.Dataset, path: Path) -> Path:
    """The avalanche catalog (variables on `event`) as `<run>_events.csv`, one row per
    avalanche (a header only when the run has none; partial: 1, 0, empty = unknown)."""
    from .dataset import EVENT_DIM

    from ..definitions import EVENT_VARS

    cols = _columns(ds, EVENT_DIM) or list(EVENT_VARS)  # a run processed before the catalog: header only
    data = {c: ds[c].values if c in ds.variables else np.zeros(0) for c in cols}
    if "partial" in data:
        data["partial"] = np.array([None if v < 0 else int(v) for v in data["partial"]], dtype=object)
    _write_table(path, cols, data)
    return path


def write_summary_csv(ds: xr.Dataset, path: str | Path) -> Path:
    """The summary Dataset (dimension `run`) as one CSV row per run; column names carry the units."""
    path = Path(path)
    cols = ["run_id"] + [n for n, v in ds.variables.items() if n != "run_id" and v.dims == ("run",)]
    data = {}
    for c in cols:
        vals = ds[c].values
        fill = ds[c].encoding.get("_FillValue")
        if fill is not None and vals.dtype.kind in "iu":
            vals = np.array([None if x == fill else int(x) for x in vals], dtype=object)
        data[c] = vals
    _write_table(path, cols, data)
    return path


WRITER = Writer(
    name="csv", suffix=SUFFIX, write_run=write_series_csv, write_summary=write_summary_csv, sidecars=(SIDECAR_SUFFIX, EVENTS_SUFFIX),
    description="CSV of the series t, area, X, theta, apex, h (empty cell = missing); the .json beside it gives each "
                "column's units and long_name, the run's metadata, summary and provenance; <run_id>_events.csv is the "
                "avalanche catalog (one row per avalanche, units in docs/definitions.md). The space-time fields are "
                "only in the netcdf and zarr formats.")
