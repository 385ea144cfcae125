"""`heaparchive figures`: the paper's figures (Figs. 1b, 2, 3, 4a/b, 5 and the
avalanche statistics) from one archive version, each as a 300 dpi PNG and as
vector PDF and SVG, with a README.txt naming the snapshot, what each file shows
and the suspect runs left out.  Written into a temporary folder beside OUTDIR and
renamed into place, so a failure never leaves half a set.
"""

from __future__ import annotations

import shutil
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

from . import events as event_figures, paper, plots
from ..archive.space import translated
from ..errors import InputError, NotFoundError
from ..outputs import MARK, check_outdir, marked_files, place_outdir, write_mark
from .plots import SUFFIXES
from ..archive.query import catalog, cell_length_cm, events_over_runs, leave_out_suspect, run_events, run_products, variable_series
from .._progress import ProgressFn, noop
from .._staging import staging_dir

__all__ = ["DPI", "make_figures", "representative_run"]

DPI = 300
#: the paper's Fig. 2 run
PAPER_EXAMPLE = {"F_in_cm2_s": 2.68, "h_cm": 1.5}


def representative_run(rows: Sequence[Mapping[str, Any]]) -> str | None:
    """The processed intermittent fixed-h run closest to the paper's example (F_in 2.68
    cm2/s, h 1.5 cm; relative distance), else the first processed run, else None."""
    done = [r for r in rows if r.get("processed")]
    inter = [r for r in done if r.get("regime") == "intermittent" and r.get("F_in_cm2_s") and r.get("h_cm")]
    if inter:
        def dist(r):
            return sum(((r[k] - v) / v) ** 2 for k, v in PAPER_EXAMPLE.items())
        return min(inter, key=dist)["run_id"]
    return done[0]["run_id"] if done else None


def _check_outdir(outdir: Path, force: bool) -> None:
    check_outdir(outdir, "figures", force=force, listed=marked_files("figures"))
    if not outdir.parent.is_dir():
        raise InputError(f"figures: folder {str(outdir.parent)!r} does not exist")


def _plan(view, rows, run_id, where) -> list[tuple[str, str, Callable[[Path], Any]]]:
    """(file stem, what it shows, draw(path)) of every figure the data can make."""
    from ..analysis.compare import compare

    result = compare(rows, length_cm=cell_length_cm(rows))
    kept = {r["run_id"] for r in rows}
    out = []
    if run_id is not None:
        prods = run_products(view, run_id)
        try:
            events = run_events(view, run_id)["events"]
        except NotFoundError:
            events = []
        if prods.get("surface") is not None and prods.get("wall_line") is not None:
            out.append(("fig1b-spacetime", f"Fig. 1b: run {run_id}, dh/dt over (t, x) with the toe and the "
                        "avalanche starts; the wall-line diagram with the apex and the container outlet",
                        lambda p: event_figures.plot_event_spacetime(prods["surface"], prods["wall_line"],
                                                                    prods["series"], events, p, dpi=DPI)))
        out.append(("fig2-series", f"Fig. 2: run {run_id}, area (F_in), X (sqrt(t) fit, X_c, t_c) and theta "
                    "(theta_s, the paper's 33.5 deg) against t",
                    lambda p: paper.plot_fig2(prods["series"], p, dpi=DPI)))
    out += [
        ("fig3-collapse", "Fig. 3: X_c against F_in sqrt(h) and t_c against F_in h, fitted P and the paper's "
         "P = 3.27 s/cm^1.5", lambda p: paper.plot_collapse(rows, result, p, dpi=DPI)),
        ("fig4a-scaling", "Fig. 3a/4a: X_c against F_in and h with the model lines; P against F_in and h "
         "(fit, spread, stderr, Table 1)", lambda p: plots.plot_scaling(rows, result, p, dpi=DPI)),
        ("fig4b-tc-h", "Fig. 4b: t_c against h per flux group, fitted lines and the paper's model",
         lambda p: paper.plot_tc_h(rows, result, p, dpi=DPI)),
        ("fig5-compare", "Fig. 5: h against X and t, fixed-h curves, variable-h runs (model, measured, "
         "predicted and measured transitions), the paper's lines",
         lambda p: paper.plot_fig5_paper(result, rows, p, series=variable_series(view, rows), dpi=DPI)),
        ("events-stats", "avalanche catalog: dtheta, dX, tau/tau_mass distributions and their trends "
         "with F_in and h", lambda p: event_figures.plot_event_stats(
            [r for r in events_over_runs(view, where) if r["run_id"] in kept], p, dpi=DPI)),
    ]
    return out


def _readme(view, plan, suspect, run_id, include_suspect: bool) -> str:
    lines = [f"heaparchive figures, archive snapshot {view.snapshot}",
             f"representative run (Figs. 1b, 2): {run_id or 'none processed'}", ""]
    for stem, what, _ in plan:
        lines.append(f"{stem}.{{{','.join(SUFFIXES)}}}: {what}")
    lines.append("")
    if include_suspect:
        lines.append("suspect runs: kept (--include-suspect)")
    elif suspect:
        lines.append("suspect runs left out:")
        lines += [f"  {s['run_id']}: {', '.join(s['flags'])}" for s in suspect]
    else:
        lines.append("suspect runs left out: none")
    return "\n".join(lines) + "\n"


def make_figures(view, outdir, *, where: str | None = None, include_suspect: bool = False,
                 force: bool = False, progress: ProgressFn = noop) -> list[Path]:
    """Write every figure (PNG 300 dpi, PDF, SVG) and README.txt into OUTDIR (which must be
    absent or empty, or with `force` hold only an earlier set of figures); returns the files
    written, as they are under OUTDIR."""
    outdir = Path(outdir).absolute()
    _check_outdir(outdir, force)
    rows, suspect = leave_out_suspect(catalog(view.root, where), include_suspect)
    if not any(r.get("processed") for r in rows):
        raise InputError("figures: no processed run" + (f" matches --where {where!r}" if where else ""))
    run_id = representative_run(rows)
    progress(f"reading {len(rows)} run(s)")
    plan = _plan(view, rows, run_id, where)
    with translated(f"figures {outdir}", outdir.parent, unchanged=f"nothing was left at {outdir}"):
        names = _draw(view, plan, outdir, suspect=suspect, run_id=run_id, include_suspect=include_suspect,
                      progress=progress)
    return [outdir / n for n in names]


def _draw(view, plan, outdir: Path, *, suspect, run_id, include_suspect: bool,
          progress: ProgressFn = noop) -> list[str]:
    """Draw every figure in a hidden folder beside OUTDIR and rename it into place; the file names."""
    tmp = staging_dir(outdir)
    try:
        names = []
        for i, (stem, _, draw) in enumerate(plan):
            progress(f"{stem} ({i + 1}/{len(plan)})")
            for suf in SUFFIXES:
                draw(tmp / f"{stem}.{suf}")
                names.append(f"{stem}.{suf}")
        (tmp / "README.txt").write_text(_readme(view, plan, suspect, run_id, include_suspect))
        names.append("README.txt")
        write_mark(tmp, "figures")
        names.append(MARK)
        place_outdir(tmp, outdir)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return names
