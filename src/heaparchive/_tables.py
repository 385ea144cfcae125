"""A table of parameters (a TOML/JSON section, a dict) into a frozen dataclass,
refusing the keys the dataclass does not have."""

from __future__ import annotations

import math
from dataclasses import fields
from typing import Any, Callable

from heaparchive.errors import InputError


def dataclass_from_dict(cls, d: Any, *, unknown: Callable[[list[str], list[str]], Exception],
                        not_a_dict: Callable[[Any], Exception] | None = None,
                        values: Callable[[type, dict], dict] | None = None):
    """`cls(**d)`, or `cls(**values(cls, d))` when `values` is given.

    Keys that are not fields of `cls` raise `unknown(unknown_keys, field_names)`
    (both sorted); a `d` that is not a dict raises `not_a_dict(d)` when that is given."""
    if not_a_dict is not None and not isinstance(d, dict):
        raise not_a_dict(d)
    known = sorted(f.name for f in fields(cls))
    bad = sorted(set(d) - set(known))
    if bad:
        raise unknown(bad, known)
    return cls(**(values(cls, d) if values is not None else d))


def params_from_table(cls, d: dict | None, section: str):
    """`cls(**d)` (defaults when `d` is None), refusing a non-table or unknown
    keys with one line that names the section and the keys it accepts."""
    if d is None:
        return cls()
    return dataclass_from_dict(
        cls, d,
        not_a_dict=lambda v: InputError(f"{section}: expected a table of parameters, got {type(v).__name__}"),
        unknown=lambda bad, known: InputError(
            f"{section}: unknown parameter(s) {', '.join(bad)}; expected some of {', '.join(known)}"))


def check_numbers(obj, section: str, *, positive: bool = False) -> None:
    """Every field of a parameter dataclass a finite number >= 0 (> 0 with `positive`),
    else an InputError naming `section.field`."""
    for f in fields(obj):
        v = getattr(obj, f.name)
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or \
                (v <= 0 if positive else v < 0):
            raise InputError(f"{section}.{f.name}: expected a finite number {'> 0' if positive else '>= 0'}, got {v!r}")
