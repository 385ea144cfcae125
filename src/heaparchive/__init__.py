"""heaparchive: versioned archive and analysis of growing granular heaps.

Ingest Hele-Shaw cell videos and rig logs into an icechunk/Zarr archive,
measure the heap (area, base length X, slope theta, apex, drop height h),
find the continuous-to-intermittent transition (X_c, t_c, theta_s), and
compare fixed-h runs with variable-h predictions.

From Python (docs/api.md; the CLI is one client of these)::

    import heaparchive as ha
    arch = ha.open_archive("heap-archive", at="paper-v1")   # read-only unless mode="w"
    arch.runs(where='mode == "fixed"')                      # pandas DataFrame, one row per run
    run = arch.run(run_id)
    run.summary, run.series(), run.spacetime(), run.events()
    arch.compare().plot("fig5.png")

The names are imported on first use: ``import heaparchive`` loads nothing heavy.
"""

from ._lazy import lazy_attributes

__version__ = "0.1.0"

_WHERE = {
    "open_archive": "api.archive", "Archive": "api.archive", "Run": "api.run", "Comparison": "api.comparison",
    "HeapArchiveError": "errors", "InputError": "errors", "NotFoundError": "errors", "ArchiveError": "errors",
    "ReadOnlyError": "errors", "AnalysisError": "errors",
}

__all__ = ["open_archive", "Archive", "Run", "Comparison", "HeapArchiveError", "InputError", "NotFoundError",
           "ArchiveError", "ReadOnlyError", "AnalysisError", "__version__"]

__getattr__ = lazy_attributes(__name__, _WHERE, globals())
