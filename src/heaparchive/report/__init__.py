"""The browsable report: a static, offline HTML site of one archive version (`heaparchive report`)."""

from .build import build_report

__all__ = ["build_report"]
