"""CF-1.10 conventions shared by the export writers (no archive, no I/O).

Choices, and why (docs/export.md repeats them for collaborators):

* `t` (and `t_video`) are coordinate variables in seconds, `units = "s"`, with
  no `axis` and no `standard_name`. CF §4.4 identifies a *time coordinate* by
  `axis = "T"` or `standard_name = "time"` and then requires units of the form
  "s since <epoch>". Our t is an elapsed duration since an event (first grains
  on the floor) whose wall-clock instant is not recorded; inventing an epoch
  would be wrong, and the compliance checker fails `axis = "T"` with plain "s".
  So t is a plain coordinate whose `long_name` says what it is.
* `xpos` and `ypos` are positions in the cell (cm), not geographic: no `axis` (the
  checker would take axis X/Y for longitude/latitude).
* Missing floating-point values are NaN and `_FillValue = NaN` is declared
  (readers that ignore attributes, e.g. h5py and pandas, then see NaN too).
  Integer summary values that are missing use `_FillValue = -1`.
  Coordinate variables carry no `_FillValue` (CF §2.5.1).
* Summary numbers are scalar variables (each with units and long_name); the
  text values (run_id, mode, regime) and the run metadata are global attributes.
"""

from __future__ import annotations

import re
from typing import Any

import numpy as np
from .. import _json

CONVENTIONS = "CF-1.10"

#: How to cite the method; written in `references` and README.txt.
REFERENCE = ("Alonso-Llanes, Mart\u00ednez, Batista-Leyva, Toussaint, Altshuler: "
             "Continuous to intermittent flows in growing granular heaps")

INT_FILL = -1

_ATTR_NAME_BAD = re.compile(r"[^A-Za-z0-9_]")


def attr_name(*parts: str) -> str:
    """A CF-safe attribute name (letters, digits, underscores, starting with a letter)."""
    name = _ATTR_NAME_BAD.sub("_", "_".join(p for p in parts if p))
    name = re.sub(r"_+", "_", name).strip("_")
    if not name or not name[0].isalpha():
        name = "a_" + name
    return name


def attr_value(v: Any) -> Any | None:
    """A value netCDF/Zarr attributes can hold (str, number, 1-D numeric array); None drops it."""
    if v is None:
        return None
    if isinstance(v, bool) or isinstance(v, np.bool_):
        return "true" if v else "false"
    if isinstance(v, (int, np.integer)):
        return int(v) if -(2 ** 63) <= int(v) < 2 ** 63 else str(v)
    if isinstance(v, (float, np.floating)):
        return float(v)
    if isinstance(v, str):
        return v
    if isinstance(v, (list, tuple)) and v and all(isinstance(e, (int, float)) and not isinstance(e, bool) for e in v):
        return np.asarray(v, dtype=np.float64 if any(isinstance(e, float) for e in v) else np.int64)
    return dumps(v)


def flatten_attrs(prefix: str, d: dict, out: dict | None = None) -> dict:
    """Nested dict -> flat CF-safe attributes `prefix_key_subkey` (first name wins on a clash)."""
    out = {} if out is None else out
    for k, v in d.items():
        if isinstance(v, dict):
            flatten_attrs(attr_name(prefix, str(k)), v, out)
            continue
        val = attr_value(v)
        name = attr_name(prefix, str(k))
        if val is not None and name not in out:
            out[name] = val
    return out


def dumps(obj: Any) -> str:
    """Compact, stable JSON (the lossless copies of metadata, summary, provenance)."""
    return _json.dumps(obj, sort_keys=True, separators=(",", ":"))




def encoding(ds, *, compress: dict | None = None) -> dict:
    """Per-variable encoding for a CF file: NaN fill for floats, none on coordinate
    variables, the variable's own `_FillValue` (from its encoding) for integers."""
    enc: dict[str, dict] = {}
    for name, var in ds.variables.items():
        e: dict[str, Any] = {}
        fill = var.encoding.get("_FillValue")
        if name in ds.dims:
            e["_FillValue"] = None
        elif var.dtype.kind == "f":
            e["_FillValue"] = var.dtype.type(np.nan)
        elif var.dtype.kind in "iu":
            e["_FillValue"] = None if fill is None else var.dtype.type(fill)
        if compress and var.ndim >= 1 and var.dtype.kind in "fiub" and var.size > 0:
            e.update(compress)
        enc[name] = e
    return enc
