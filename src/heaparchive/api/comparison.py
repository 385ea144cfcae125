"""`Comparison`: ``heaparchive compare`` as an object: the fixed-h runs fitted per flux group, the
variable-h runs predicted, as DataFrames, with the text table and the Fig. 5 analogue."""

from __future__ import annotations

import os
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ..errors import InputError

if TYPE_CHECKING:  # pragma: no cover
    import pandas as pd

    from ..archive.repo import View

__all__ = ["Comparison", "check_options", "compare_runs"]

UNCERTAINTIES = ("delta", "bootstrap", "none")
FLUX_SCALINGS = ("per-flux", "group")


def check_options(uncertainty: str, flux_scaling: str) -> None:
    """InputError naming a bad `uncertainty` or `flux_scaling` (the CLI's option names)."""
    if uncertainty not in UNCERTAINTIES:
        raise InputError(f"--uncertainty: expected delta, bootstrap or none, got {uncertainty!r}")
    if flux_scaling not in FLUX_SCALINGS:
        raise InputError(f"--flux-scaling: expected per-flux or group, got {flux_scaling!r}")


def compare_runs(view: "View", where: str | None = None, *, include_suspect: bool = False, flux_tol: float = 0.15,
                 uncertainty: str = "delta", flux_scaling: str = "per-flux") -> "Comparison":
    """Compare the runs of `view` selected by `where` (suspect runs left out unless `include_suspect`)."""
    from ..analysis.compare import compare
    from ..archive.query import catalog, cell_length_cm, leave_out_suspect

    check_options(uncertainty, flux_scaling)
    rows, suspect = leave_out_suspect(catalog(view.root, where), include_suspect)
    result = compare(rows, flux_tol=flux_tol, length_cm=cell_length_cm(rows), uncertainty=uncertainty,
                     flux_scaling=flux_scaling)
    result["snapshot"] = view.snapshot
    result["suspect_left_out"] = suspect
    return Comparison(view, result, rows)


class Comparison:
    """The result of :meth:`heaparchive.Archive.compare`. :attr:`result` is the ``compare --json``
    document; :attr:`groups` and :attr:`predictions` are its tables as DataFrames; :meth:`table` is the
    CLI's text; :meth:`plot` draws Fig. 5."""

    def __init__(self, view: "View", result: dict, rows: list[dict]):
        self._view = view
        self.result = result
        self.rows = rows

    def __repr__(self) -> str:
        o = self.result.get("overall") or {}
        return (f"<heaparchive.Comparison at {self.result.get('snapshot')}: {o.get('n_runs')} fixed-h runs in "
                f"{o.get('n_groups')} groups, {o.get('n_variable')} variable-h runs>")

    @property
    def overall(self) -> dict:
        """P, its spread and stderr, counts, the mean prediction errors (``compare --json`` "overall")."""
        return self.result["overall"]

    @property
    def suspect_left_out(self) -> list[dict]:
        """The suspect runs the fits left out, with their flags."""
        return self.result["suspect_left_out"]

    @property
    def groups(self) -> "pd.DataFrame":
        """One row per flux group: its mean flux, P, the quadratic and t_c line fits, counts."""
        from ._frames import records_frame

        rows = [{k: v for k, v in g.items() if not isinstance(v, (list, dict))} for g in self.result["groups"]]
        return records_frame(rows, attrs={"snapshot": self.result.get("snapshot")})

    @property
    def predictions(self) -> "pd.DataFrame":
        """One row per variable-h run, indexed by run_id: predicted and measured X_c, t_c, their
        intervals and relative errors."""
        from ._frames import records_frame

        rows = [{k: v for k, v in p.items() if not isinstance(v, (list, dict))} for p in self.result["predictions"]]
        return records_frame(rows, index="run_id", attrs={"snapshot": self.result.get("snapshot")})

    def table(self) -> str:
        """The fixed-width text table ``heaparchive compare`` prints."""
        from ..analysis.compare import format_table

        return format_table(self.result)

    def plot(self, path: str | os.PathLike, *, dpi: float = 100, paper_lines: bool = False) -> Path:
        """Fig. 5's analogue (h against X and t; PNG, PDF or SVG by suffix) with the measured series of
        the variable-h runs; returns the path written (``compare --plot``)."""
        from ..archive.query import variable_series
        from ..figures.plots import plot_compare

        return plot_compare(self.result, self.rows, path, dpi=dpi, series=variable_series(self._view, self.rows),
                            paper_lines=paper_lines)

    def to_dict(self) -> dict[str, Any]:
        """The ``compare --json`` document."""
        return self.result
