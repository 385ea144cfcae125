"""A parameter table (a TOML/JSON section) into a frozen parameter dataclass."""

from __future__ import annotations

from dataclasses import fields

from heaparchive.errors import InputError


def params_from_table(cls, d: dict | None, section: str):
    """`cls(**d)` (defaults when `d` is None), refusing a non-table or unknown
    keys with one line that names the section and the keys it accepts."""
    if d is None:
        return cls()
    if not isinstance(d, dict):
        raise InputError(f"{section}: expected a table of parameters, got {type(d).__name__}")
    known = {f.name for f in fields(cls)}
    unknown = sorted(set(d) - known)
    if unknown:
        raise InputError(f"{section}: unknown parameter(s) {', '.join(unknown)}; expected some of {', '.join(sorted(known))}")
    return cls(**d)
