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
