"""`heaparchive report OUTDIR`: a static site of one archive version, opened from the file system.

    OUTDIR/
      index.html            the catalog: sortable, filterable (assets/report.js)
      runs/<run_id>.html    one page per run: summary, quality, calibration, provenance, figures, events
      compare.html          Fig. 5 analogue, prediction table, scaling figures; suspect runs left out
      figures/*.png         drawn by figures/plots.py
      assets/report.css, assets/report.js

Nothing is fetched from the network: every link is relative, the CSS and the
script are local files. The site is built in a hidden folder next to OUTDIR and
renamed into place when complete, so a failure never leaves half a report.
"""

from __future__ import annotations

import datetime as dt
import shutil
from pathlib import Path
from typing import Any, Mapping

from .. import __version__
from ..analysis.compare import compare
from ..archive.space import translated
from ..errors import InputError, NotFoundError
from ..outputs import check_outdir as check_outdir_of, folder_files, marked_files, place_outdir, write_mark
from ..archive.query import catalog, cell_length_cm, leave_out_suspect, run_products, show_run, variable_series
from . import pages
from .events import EVENT_COLUMNS, run_events
from ..figures.for_report import compare_figures, run_figures
from .render import GENERATOR, copy_assets, render
from .._progress import ProgressFn, noop
from .._staging import staging_dir

#: the cell length when no run gives one (the paper's cell), cm


def build_report(view, outdir, where: str | None = None, *, ref: str | None = None, force: bool = False,
                 include_suspect: bool = False, progress: ProgressFn = noop) -> list[Path]:
    """Write the report of the runs selected by `where` at this archive version; the files written
    (paths under OUTDIR). OUTDIR must be absent or empty, or (with `force`) an earlier report.
    The comparison leaves suspect runs out, as `compare` does, unless `include_suspect`."""
    outdir = Path(outdir).absolute()
    check_outdir(outdir, force=force)
    rows = catalog(view.root, where)
    if not rows:  # as `figures` does: an empty site would look like a report of nothing wrong
        raise InputError("report: " + (f"no run matches --where {where!r}" if where else "the archive has no run yet"))
    shows = {r["run_id"]: show_run(view, r["run_id"]) for r in rows}
    site = {"snapshot": view.snapshot, "ref": ref or "main", "where": where, "version": __version__,
            "created": dt.datetime.now(dt.timezone.utc).replace(microsecond=0).isoformat().replace("+00:00", "Z")}
    with translated(f"report {outdir}", outdir.parent, unchanged=f"nothing was left at {outdir}"):
        _build(view, outdir, rows, shows, site, include_suspect, progress=progress)
    return sorted(p for p in outdir.rglob("*") if p.is_file())


def _build(view, outdir: Path, rows: list[dict], shows: dict, site: dict, include_suspect: bool, *,
           progress: ProgressFn = noop) -> None:
    """Write the site in a hidden folder beside OUTDIR and rename it into place."""
    outdir.parent.mkdir(parents=True, exist_ok=True)
    tmp = staging_dir(outdir)
    try:
        copy_assets(tmp)
        index = [pages.index_row(r, shows[r["run_id"]]) for r in rows]
        for i, row in enumerate(rows):
            neighbours = (rows[i - 1]["run_id"] if i else None, rows[i + 1]["run_id"] if i + 1 < len(rows) else None)
            progress(f"run page {i + 1}/{len(rows)} ({row['run_id']})")
            _run_page(view, shows[row["run_id"]], neighbours, site, tmp)
        kept = leave_out_suspect(rows, include_suspect)
        progress("compare and scaling page")
        _compare_page(kept, shows, site, tmp, series=variable_series(view, kept[0]))
        render("index.html.j2", tmp / "index.html", root="", site=site, rows=index, columns=pages.INDEX_COLUMNS,
               menus={k: pages.choices(index, k) for k in ("mode", "regime", "quality")})
        write_mark(tmp, "report")
        place_outdir(tmp, outdir)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise


#: what a report writes, for reports made before reports were marked (`outputs.MARK`)
_LEGACY = ("index.html", "compare.html", "runs/", "figures/", "assets/")


def report_files(folder: Path) -> dict[str, int] | None:
    """The files (path -> size) an earlier report wrote: as its mark lists them, or, for a report
    made before marks, every file where a report puts its files when its index.html says it is one."""
    listed = marked_files("report")(folder)
    if listed is not None:
        return listed
    index = folder / "index.html"
    try:
        if not (index.is_file() and f'content="{GENERATOR}"' in index.read_text(encoding="utf-8", errors="replace")):
            return None
    except OSError:
        return None
    files = folder_files(folder)
    return {p: n for p, n in files.items() if p in _LEGACY or p.startswith(_LEGACY[2:])}


def check_outdir(outdir: Path, *, force: bool) -> None:
    """Refuse a file, a non-empty folder unless `force` and it holds only an earlier report, and an
    archive or any other file even with `force` (`outputs.check_outdir`)."""
    check_outdir_of(outdir, "report", force=force, listed=report_files)


def _products(view, show: Mapping[str, Any]) -> dict | None:
    if not show.get("processed"):
        return None
    try:
        return run_products(view, show["run_id"])
    except NotFoundError:
        return None


def _run_page(view, show: Mapping[str, Any], neighbours: tuple, site: dict, outdir: Path) -> Path:
    """One run's page with its figures (drawn into OUTDIR/figures/)."""
    rid = show["run_id"]
    figs = run_figures(_products(view, show), rid, outdir)
    events = run_events(view, rid) if show.get("processed") else None
    return render("run.html.j2", outdir / "runs" / f"{rid}.html", root="../", site=site, run=show,
                  summary=pages.summary_rows(show), flags=pages.quality_flags(show),
                  calibration=pages.calibration(show), provenance=pages.provenance(show),
                  metadata=pages.metadata_items(show.get("metadata") or {}), figures=figs, events=events,
                  event_columns=EVENT_COLUMNS, previous=neighbours[0], next=neighbours[1])


def _compare_page(selection: tuple[list[dict], list[dict]], shows: Mapping[str, Mapping], site: dict,
                  outdir: Path, *, series: Mapping[str, Any] | None = None) -> Path:
    """Fixed-h against variable-h, as `heaparchive compare` does it: (rows kept, suspect runs left out)."""
    kept, suspect = selection
    result = compare(kept, length_cm=cell_length_cm(kept))
    figs = compare_figures(result, kept, outdir, series)
    return render("compare.html.j2", outdir / "compare.html", root="", site=site, figures=figs,
                  groups=pages.group_rows(result), predictions=pages.prediction_rows(result),
                  overall=pages.overall(result), notes=result.get("notes") or [], suspect=suspect,
                  params=result.get("params") or {}, suspect_kept=[r["run_id"] for r in kept if r.get("quality") == "suspect"])
