"""The export formats: name -> Writer, in the order the CLI and messages list them.

A new format is a module `fmt_<name>.py` defining `WRITER` (see :mod:`.writer`),
named here."""

from __future__ import annotations

from . import fmt_csv, fmt_netcdf, fmt_zarr
from .writer import Writer

WRITERS: dict[str, Writer] = {w.name: w for w in (fmt_netcdf.WRITER, fmt_csv.WRITER, fmt_zarr.WRITER)}
FORMATS: tuple[str, ...] = tuple(WRITERS)


def help_text() -> str:
    """The formats for the --format help: 'a, b or c.'"""
    labels = [w.label or w.name for w in WRITERS.values()]
    return (f"{', '.join(labels[:-1])} or {labels[-1]}." if len(labels) > 1 else f"{labels[0]}.")
