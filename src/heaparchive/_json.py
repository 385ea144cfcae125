"""JSON for numpy values: the one `default=` hook every writer of JSON uses."""

from __future__ import annotations

import numpy as np


def json_default(o):
    """numpy scalars and arrays as plain JSON values; anything else is an error."""
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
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
