"""The Python face of the archive: :func:`open_archive` and the objects it gives.

Modules: `archive` (`open_archive`, `Archive`: one version's catalog, runs, comparison, history
and the writes), `run` (`Run`: one run's summary, series, space-time field, events), `comparison`
(`Comparison`). The names are re-exported by `heaparchive` itself; nothing heavy is imported
until it is used (pandas and xarray on the first table or Dataset).
"""

from __future__ import annotations

from .._lazy import lazy_attributes

_WHERE = {"open_archive": "archive", "Archive": "archive", "Run": "run", "Comparison": "comparison"}

__all__ = sorted(_WHERE)

__getattr__ = lazy_attributes(__name__, _WHERE, globals())
