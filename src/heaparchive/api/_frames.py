"""The API's tables as pandas DataFrames: the catalog, the history, a run's events, a comparison's
groups and predictions. Each carries what the exports carry: units (``df.attrs["units"]``, column
-> UDUNITS string) and where it came from (``df.attrs["snapshot"]``)."""

from __future__ import annotations

from typing import Any, Iterable, Mapping, Sequence

import pandas as pd

from ..definitions import EVENT_VARS, SUMMARY_VARS

#: units of the catalog columns that are not summary values of the same name
_CATALOG_UNITS = {"h_cm": "cm", "cell_length_cm": "cm", "cell_width_mm": "mm", "grain_diameter_mm": "mm",
                  "h_at_transition_cm": "cm", "fps": "s-1", "width": "pixel", "height": "pixel",
                  "t_c_sawtooth_s": "s", "X_c_sawtooth_cm": "cm"}


def column_units(columns: Iterable[str]) -> dict[str, str]:
    """Column -> unit for the columns that have one (a ``<key>_stderr`` has its key's unit)."""
    out = {}
    for c in columns:
        base = c[: -len("_stderr")] if c.endswith("_stderr") else c
        unit = _CATALOG_UNITS.get(base) or (SUMMARY_VARS.get(base) or (None,))[0]
        if unit:
            out[c] = unit
    return out


def records_frame(rows: Sequence[Mapping[str, Any]], *, index: str | None = None, columns: Sequence[str] = (),
                  attrs: Mapping[str, Any] | None = None) -> pd.DataFrame:
    """A DataFrame of dict rows (None -> NaN in numeric columns), indexed by `index`, with units."""
    df = pd.DataFrame.from_records(list(rows), columns=list(columns) or None)
    if index is not None and index in df.columns:
        df = df.set_index(index)
    df.attrs.update(attrs or {})
    df.attrs["units"] = column_units(df.columns)
    return df


def catalog_frame(rows: list[dict], snapshot: str) -> pd.DataFrame:
    """The catalog rows, one per run, indexed by run_id."""
    from ..archive.query import CATALOG_COLUMNS

    cols = list(CATALOG_COLUMNS) + sorted({k for r in rows for k in r} - set(CATALOG_COLUMNS))
    return records_frame(rows, index="run_id", columns=cols, attrs={"snapshot": snapshot})


def history_frame(versions: list, tags: Mapping[str, str]) -> pd.DataFrame:
    """One row per version, newest first: snapshot, time (UTC), user, command, message, tags."""
    by_sid: dict[str, list[str]] = {}
    for name, sid in sorted(tags.items()):
        by_sid.setdefault(sid, []).append(name)
    rows = [{"snapshot": v.id, "time": pd.Timestamp(v.time), "user": v.metadata.get("user"),
             "command": v.metadata.get("command"), "message": v.message, "tags": by_sid.get(v.id, [])}
            for v in versions]
    return pd.DataFrame(rows, columns=["snapshot", "time", "user", "command", "message", "tags"])


def events_frame(cols: Mapping[str, Any], *, run_id: str, snapshot: str) -> pd.DataFrame:
    """A run's event catalog (products/events), one row per avalanche in time order; NaN where not
    measurable, `partial` as True / False / <NA> (unknown)."""
    data = {}
    for name in [n for n in EVENT_VARS if n in cols] + sorted(set(cols) - set(EVENT_VARS)):
        if name == "partial":
            flag = pd.array(cols[name], dtype="Int8")
            data[name] = pd.array([None if f < 0 else bool(f) for f in flag], dtype="boolean")
        else:
            data[name] = pd.Series(cols[name], dtype="float64")
    df = pd.DataFrame(data)
    df.index.name = "event"
    df.attrs.update({"run_id": run_id, "snapshot": snapshot,
                     "units": {k: EVENT_VARS[k][0] for k in df.columns if k in EVENT_VARS and k != "partial"},
                     "long_names": {k: EVENT_VARS[k][1] for k in df.columns if k in EVENT_VARS}})
    return df
