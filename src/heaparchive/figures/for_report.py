"""The report's figures, drawn by figures/plots.py into OUTDIR/figures/.

Each function returns, per figure, its path relative to OUTDIR, or the reason
it is not there (shown on the page in its place).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Mapping, Sequence

from . import plots
from ..errors import InputError

FIGURES = "figures"


def _figure(draw, rel: str, outdir: Path) -> dict:
    """Draw one figure; a figure the data cannot make (InputError from plots.py) becomes its reason."""
    (outdir / rel).parent.mkdir(parents=True, exist_ok=True)
    try:
        draw(outdir / rel)
    except InputError as e:
        return {"path": None, "reason": str(e)}
    return {"path": rel, "reason": None}


def run_figures(prods: Mapping[str, Any] | None, run_id: str, outdir: Path) -> dict[str, dict]:
    """A run's series figure (Fig. 2 analogue) and space-time diagrams (Fig. 1b analogue)."""
    if prods is None:
        why = "not processed yet"
        return {"series": {"path": None, "reason": why}, "spacetime": {"path": None, "reason": why}}
    out = {"series": _figure(lambda p: plots.plot_series(prods["series"], p), f"{FIGURES}/{run_id}-series.png",
                             outdir)}
    if prods.get("surface") is None or prods.get("wall_line") is None:
        out["spacetime"] = {"path": None, "reason": "no space-time products (the pipeline that processed this "
                                                    "run does not keep them)"}
    else:
        out["spacetime"] = _figure(lambda p: plots.plot_spacetime(prods["surface"], prods["wall_line"], p),
                                   f"{FIGURES}/{run_id}-spacetime.png", outdir)
    return out


def compare_figures(result: Mapping[str, Any], rows: Sequence[Mapping[str, Any]], outdir: Path,
                    series: Mapping[str, Any] | None = None) -> dict[str, dict]:
    """The Fig. 5 analogue and the scaling figures (Figs. 3-4 analogues) over the runs kept."""
    if not rows:
        why = "no run to compare"
        return {"compare": {"path": None, "reason": why}, "scaling": {"path": None, "reason": why}}
    return {"compare": _figure(lambda p: plots.plot_compare(result, rows, p, series=series), f"{FIGURES}/compare.png", outdir),
            "scaling": _figure(lambda p: plots.plot_scaling(rows, result, p), f"{FIGURES}/scaling.png", outdir)}
