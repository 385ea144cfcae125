"""JSON for numpy values: the one sanitiser and the one `default=` hook every writer of JSON uses."""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from typing import Any

import numpy as np


def json_default(o, *, fallback=None):
    """numpy scalars and arrays as plain JSON values; anything else is an error,
    or `fallback(o)` when a fallback is given (e.g. `str`)."""
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    if fallback is not None:
        return fallback(o)
    raise TypeError(f"not JSON serialisable: {type(o).__name__}")


def finite_or_none(v) -> float | None:
    """A finite float, or None for missing, bool, NaN, inf or not-a-number values (JSON-safe)."""
    if v is None or isinstance(v, bool):
        return None
    try:
        f = float(v)
    except (TypeError, ValueError):
        return None
    return f if np.isfinite(f) else None


def clean(obj: Any, *, bad: list[str] | None = None, path: str = "") -> Any:
    """A copy of `obj` in plain JSON types: mappings as dicts with str keys, lists,
    tuples and numpy arrays as lists, numpy scalars as Python values, NaN and inf
    as None. Anything else is kept as it is.

    When `bad` is a list, the path of every non-finite value replaced by None is
    appended to it (``.key`` for a mapping entry, ``[i]`` for a list item, from `path`)."""
    if isinstance(obj, Mapping):
        return {str(k): clean(v, bad=bad, path=f"{path}.{k}") for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [clean(v, bad=bad, path=f"{path}[{i}]") for i, v in enumerate(obj)]
    if isinstance(obj, np.ndarray):
        return clean(obj.tolist(), bad=bad, path=path)
    if isinstance(obj, (bool, np.bool_)):
        return bool(obj)
    if isinstance(obj, (int, np.integer)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        f = float(obj)
        if math.isfinite(f):
            return f
        if bad is not None:
            bad.append(path)
        return None
    return obj


def dumps(obj: Any, **kw) -> str:
    """`json.dumps` for strict JSON: NaN and inf refused (`allow_nan=False`) and numpy
    values written as plain ones (`default=json_default`), unless `kw` says otherwise."""
    kw.setdefault("allow_nan", False)
    kw.setdefault("default", json_default)
    return json.dumps(obj, **kw)
