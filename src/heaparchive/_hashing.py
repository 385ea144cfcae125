"""Hashing parameters by value: the canonical JSON, its sha256, and the one
normalisation of numbers (an int given for a float field is that float, so a
parameter written `1` or `1.0` hashes the same)."""

from __future__ import annotations

import hashlib
import json
from dataclasses import fields
from typing import Any, Callable


def canonical_sha256(obj: Any, *, default: Callable[[Any], Any] | None = None) -> str:
    """sha256 (hex) of `obj` as canonical JSON: sorted keys, no spaces.
    `default` as for `json.dumps` (None: a value JSON cannot write is an error)."""
    text = json.dumps(obj, sort_keys=True, separators=(",", ":"), default=default)
    return hashlib.sha256(text.encode()).hexdigest()


def _is_float_field(t: Any) -> bool:
    return t is float or t == "float"


def floats_by_type(cls, d: dict) -> dict:
    """`d` with the values of `cls`'s float-typed fields spelled as floats when given
    as ints (bools are not ints here); other keys and values as they are."""
    types = {f.name: f.type for f in fields(cls)}
    return {k: (float(v) if _is_float_field(types.get(k)) and isinstance(v, int) and not isinstance(v, bool) else v)
            for k, v in d.items()}
