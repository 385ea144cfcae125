"""``compare``: fixed-h transitions against variable-h predictions (pure).

Modules: `core` (:func:`compare`, per setup and flux group), `rows` (catalog rows -> the runs
the fits see), `dicts` (the JSON-ready dicts of a result), `table` (the fixed-width text table).
"""

from .core import compare
from .rows import parse_rows
from .table import format_table

__all__ = ["compare", "format_table", "parse_rows"]
