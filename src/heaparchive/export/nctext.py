"""Text in NetCDF files as NC_CHAR, readable by every netCDF client.

MATLAB's and Octave's netCDF interfaces (Octave 7 + octave-netcdf: "unknown
type 12") cannot read NC_STRING, the variable-length type netCDF4-python and
xarray write for a non-ASCII attribute and for every text variable. So a file
holds no NC_STRING:

* a text attribute is ASCII. A non-ASCII one (`references` names Martínez) is
  transliterated (accents dropped, anything else `?`), and the original is kept
  beside it as `<name>_utf8`: NC_CHAR holding the UTF-8 bytes;
* a text variable is a char array (`(dim, string<N>)`, what CF §2.2 calls a
  string of characters), its values transliterated the same way; when one
  changed, the variable's `values_utf8` attribute holds the original values as
  a JSON list (UTF-8 bytes).

Pure: Datasets in, Datasets and encodings out.
"""

from __future__ import annotations

import json
import unicodedata
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    import xarray as xr

UTF8_SUFFIX = "_utf8"
VALUES_UTF8 = "values_utf8"


def ascii_text(s: str) -> str:
    """`s` in ASCII: accents dropped (NFKD without combining marks), any other character `?`."""
    decomposed = unicodedata.normalize("NFKD", s)
    kept = "".join(c for c in decomposed if not unicodedata.combining(c))
    return kept.encode("ascii", "replace").decode("ascii")


def char_attrs(attrs: dict) -> dict:
    """Attributes whose text is ASCII (NC_CHAR); a non-ASCII text's original as UTF-8 bytes in `<name>_utf8`."""
    out: dict = {}
    for k, v in attrs.items():
        if isinstance(v, str) and not v.isascii():
            out[k] = ascii_text(v)
            out[f"{k}{UTF8_SUFFIX}"] = v.encode("utf-8")
        else:
            out[k] = v
    return out


def _is_text(var) -> bool:
    return var.dtype.kind in "OUS"


def char_dataset(ds: xr.Dataset) -> tuple[xr.Dataset, dict[str, dict]]:
    """A copy of `ds` with ASCII text, and the encodings that write its text variables as char arrays."""
    out = ds.copy()
    enc: dict[str, dict] = {}
    for name in list(out.variables):
        var = out.variables[name]
        if _is_text(var):
            original = [str(v) for v in np.asarray(var.values).ravel()]
            ascii_vals = [ascii_text(v) for v in original]
            attrs = dict(var.attrs)
            if ascii_vals != original:
                attrs[VALUES_UTF8] = json.dumps(original, ensure_ascii=False).encode("utf-8")
            out[name] = var.copy(data=np.array(ascii_vals, dtype=object).reshape(var.shape))
            out[name].attrs = char_attrs(attrs)
            enc[name] = {"dtype": "S1"}
        else:
            out[name].attrs = char_attrs(dict(var.attrs))
    out.attrs = char_attrs(dict(ds.attrs))
    return out, enc
