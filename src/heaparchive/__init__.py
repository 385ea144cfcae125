"""heaparchive: versioned archive and analysis of growing granular heaps.

Ingest Hele-Shaw cell videos and rig logs into an icechunk/Zarr archive,
measure the heap (area, base length X, slope theta, apex, drop height h),
find the continuous-to-intermittent transition (X_c, t_c, theta_s), and
compare fixed-h runs with variable-h predictions.
"""

__version__ = "0.1.0"
