"""The catalog of runs (one row per run) and selection with `--where EXPR`.

EXPR is a small, safe expression over catalog columns, Python-like:
    mode == "fixed" and F_in_cm2_s > 1.0
    regime != "intermittent" or h_cm < 2
    material == "glass beads" and date >= "2026-03-01"
    run_id in ["a", "b"]
Only names of columns, literals, comparisons, and/or/not, and `in` lists are
allowed; a missing value (None) compares false with everything but `== None`.
Text compares without regard to case in ==, != and `in` ("Glass Beads" matches
"glass beads"); ordering (<, >=...) compares text as written. A refused EXPR
names the likely slip: `=` for `==`, `&&`/`||` for and/or, an unquoted text value.
"""

from __future__ import annotations

import ast
import difflib
import operator
import re
from typing import Any, Callable

from . import catalog as _table
from . import layout
from ..errors import InputError

#: the catalog columns (`archive.catalog.COLUMNS`)
CATALOG_COLUMNS = _table.COLUMNS

STDERR_KEYS = _table.STDERR_KEYS
SAWTOOTH_KEYS = _table.SAWTOOTH_KEYS

_quality = _table.quality


def catalog_row(root, run_id: str) -> dict:
    """One run's catalog row, from its group."""
    return _table.row(layout.run_info(root, run_id))


def catalog_entries(root) -> dict[str, dict]:
    """Every run's catalog entry (row and planning inputs) by run id, in run-id order.

    Read from the catalog table, which every commit keeps (`Archive.transaction`);
    a version without one (made before it) is scanned run by run. A run the
    table lacks but the root's sha256 index names (ingested by a writer that did
    not keep the table: an older heaparchive) is read from its group. Listing the
    run groups instead would cost as much as the scan (about 0.25 ms a run)."""
    stored = _table.read(root)
    if stored is None:
        return _table.scan(root)
    missing = sorted(set(layout.sha_index(root).values()) - set(stored))
    fresh = _table.scan(root, [rid for rid in missing if layout.has_run(root, rid)]) if missing else {}
    return dict(sorted({**stored, **fresh}.items()))


def catalog(root, where: str | None = None) -> list[dict]:
    """All catalog rows, optionally filtered by EXPR."""
    rows = [_table.public(e) for e in catalog_entries(root).values()]
    if where:
        pred = compile_where(where)
        rows = [r for r in rows if pred(r)]
    return rows


def _fold(v: Any) -> Any:
    """Text without case (lists of text too): what ==, != and `in` compare."""
    if isinstance(v, str):
        return v.casefold()
    if isinstance(v, (list, tuple)):
        return [_fold(x) for x in v]
    return v


_CMP: dict[type, Callable[[Any, Any], bool]] = {
    ast.Eq: lambda a, b: _fold(a) == _fold(b), ast.NotEq: lambda a, b: _fold(a) != _fold(b),
    ast.Lt: operator.lt, ast.LtE: operator.le, ast.Gt: operator.gt, ast.GtE: operator.ge,
    ast.In: lambda a, b: _fold(a) in _fold(b), ast.NotIn: lambda a, b: _fold(a) not in _fold(b),
}

#: slips from other query languages, and what --where spells them
_SLIPS = ((re.compile(r"&&"), "`and` for &&"), (re.compile(r"\|\|"), "`or` for ||"),
          (re.compile(r"(?<![=!<>])=(?!=)"), "`==` for ="), (re.compile(r"!(?!=)"), "`not` for !"))


def _parse_error(expr: str, msg: str) -> InputError:
    hints = [h for rx, h in _SLIPS if rx.search(_unquoted(expr))]
    tip = f"; write {', '.join(hints)}" if hints else ""
    return InputError(f"--where: cannot parse {expr!r} ({msg}){tip}, e.g. 'mode == \"fixed\" and h_cm < 3'")


def _unquoted(expr: str) -> str:
    """EXPR without its quoted text (a slip inside a string is not one)."""
    return re.sub(r"\"[^\"]*\"|'[^']*'", '""', expr)


def _unknown_name(tree: ast.AST, name: str) -> InputError:
    """An unknown column: the closest columns, or (compared with a column) a text value to quote."""
    compared = any(isinstance(n, ast.Compare) and any(isinstance(c, ast.Name) and c.id == name
                                                      for c in [n.left, *n.comparators])
                   and any(isinstance(c, ast.Name) and c.id in CATALOG_COLUMNS for c in [n.left, *n.comparators])
                   for n in ast.walk(tree))
    close = difflib.get_close_matches(name, CATALOG_COLUMNS, n=3, cutoff=0.7)
    if compared and not close:
        hint = f"; if it is a text value, quote it: \"{name}\""
    elif close:
        hint = f"; did you mean {' or '.join(close)}?"
    else:
        hint = ""
    return InputError(f"--where: unknown column {name!r}{hint} (columns: {', '.join(CATALOG_COLUMNS)})")


def compile_where(expr: str) -> Callable[[dict], bool]:
    """Parse EXPR once; return a predicate over catalog rows. Raises InputError."""
    try:
        tree = ast.parse(expr, mode="eval")
    except SyntaxError as e:
        raise _parse_error(expr, e.msg) from None

    def check(node: ast.AST) -> None:
        if isinstance(node, ast.Name):
            if node.id not in CATALOG_COLUMNS and node.id not in ("None", "True", "False"):
                raise _unknown_name(tree, node.id)
        elif not isinstance(node, (ast.Expression, ast.BoolOp, ast.And, ast.Or, ast.UnaryOp, ast.Not, ast.USub,
                                   ast.Compare, ast.Constant, ast.List, ast.Tuple, ast.Load, *_CMP)):
            raise InputError(f"--where: {type(node).__name__} is not allowed in {expr!r}")
        for child in ast.iter_child_nodes(node):
            check(child)

    check(tree)

    def ev(node: ast.AST, row: dict) -> Any:
        if isinstance(node, ast.Expression):
            return ev(node.body, row)
        if isinstance(node, ast.Constant):
            return node.value
        if isinstance(node, ast.Name):
            return {"None": None, "True": True, "False": False}.get(node.id, row.get(node.id)) \
                if node.id in ("None", "True", "False") else row.get(node.id)
        if isinstance(node, (ast.List, ast.Tuple)):
            return [ev(e, row) for e in node.elts]
        if isinstance(node, ast.UnaryOp):
            v = ev(node.operand, row)
            if isinstance(node.op, ast.Not):
                return not v
            return None if v is None else -v
        if isinstance(node, ast.BoolOp):
            vals = (ev(v, row) for v in node.values)
            return all(vals) if isinstance(node.op, ast.And) else any(vals)
        if isinstance(node, ast.Compare):
            left = ev(node.left, row)
            for op, comp in zip(node.ops, node.comparators):
                right = ev(comp, row)
                if (left is None or right is None) and not isinstance(op, (ast.Eq, ast.NotEq, ast.In, ast.NotIn)):
                    return False
                try:
                    if not _CMP[type(op)](left, right):
                        return False
                except TypeError:
                    raise InputError(f"--where: cannot compare {left!r} with {right!r} in {expr!r}") from None
                left = right
            return True
        raise InputError(f"--where: unsupported expression {expr!r}")

    return lambda row: bool(ev(tree, row))


def show_run(view, run_id: str) -> dict:
    """`show --json`: one run's metadata, summary and provenance at a version."""
    info = layout.run_info(view.root, run_id)
    meta = info["metadata"]
    feed = meta.get("feed", {})
    summ = info["summary"] or {}
    p = info["provenance"] or {}
    out = {
        "run_id": run_id, "mode": feed.get("mode"),
        "F_in_cm2_s": summ.get("F_in_cm2_s"),
        "h_cm": summ.get("h_cm") if summ else feed.get("h_cm"), "h0_cm": feed.get("h0_cm"),
        "X_c_cm": summ.get("X_c_cm"), "X_c_min_cm": summ.get("X_c_min_cm"), "t_c_s": summ.get("t_c_s"),
        **{k: summ.get(k) for k in SAWTOOTH_KEYS},
        "theta_s_deg": summ.get("theta_s_deg"), "regime": summ.get("regime"),
        "n_avalanches": summ.get("n_avalanches"), "t0_video_s": summ.get("t0_video_s"),
        "t_open_s": summ.get("t_open_s"), "t_outlet_s": summ.get("t_outlet_s", summ.get("t_open_s")),
        "processed": bool(info["summary"]),
        **{f"{k}_stderr": (summ.get(f"{k}_stderr") if summ.get(k) is not None else None) for k in STDERR_KEYS},
        "quality": _quality(summ) or None, "calibration": summ.get("calibration"),
        "provenance": {
            "pipeline": p.get("pipeline"), "pipeline_sha256": p.get("pipeline_sha256"),
            "code_version": p.get("code_version"), "input_sha256": info["ingest"].get("video_sha256"),
            "snapshot": view.snapshot, "input_snapshot": p.get("input_snapshot"), "steps": p.get("steps"),
        },
        "metadata": meta, "video": info["video"], "ingest": info["ingest"],
        "summary": summ,
    }
    return out


def run_products(view, run_id: str) -> dict:
    """A processed run's products as xarray objects: `series` (Dataset on t, with the
    summary as attrs) and, when stored, `surface` (t, x) and `wall_line` (t, y), t in s since t0."""
    import numpy as np
    import xarray as xr

    from ..errors import NotFoundError

    g = layout.run_group(view.root, run_id)
    if "products" not in g or "series" not in g["products"]:
        raise NotFoundError(f"run {run_id!r} has not been processed yet (heaparchive process {run_id})")
    summary = dict(g["products"].attrs.get("summary", {}))

    def arrays(grp):
        return {k: (grp[k], np.asarray(grp[k][:])) for k in grp.array_keys()}

    s = arrays(g["products/series"])
    t = s.pop("t")[1]
    ds = xr.Dataset({k: (("t",), v, dict(a.attrs)) for k, (a, v) in s.items()},
                    coords={"t": ("t", t, dict(g["products/series/t"].attrs))},
                    attrs={k: v for k, v in summary.items() if v is not None})
    out = {"series": ds, "surface": None, "wall_line": None, "summary": summary}
    if "measure" in g["products"]:
        m = g["products/measure"]
        t0 = summary.get("t0_video_s") or 0.0
        tm = np.asarray(m["t_video_s"][:]) - t0
        for name, other in (("surface", "x"), ("wall_line", "y")):
            if name in m and other in m:
                out[name] = xr.DataArray(np.asarray(m[name][:]), dims=("t", other),
                                         coords={"t": tm, other: np.asarray(m[other][:])},
                                         attrs=dict(m[name].attrs), name=name)
    return out


def leave_out_suspect(rows: list[dict], include_suspect: bool = False) -> tuple[list[dict], list[dict]]:
    """The rows a fit may use, and the suspect runs left out with their reasons
    (`include_suspect` keeps them all and lists none)."""
    if include_suspect:
        return list(rows), []
    kept = [r for r in rows if r.get("quality") != "suspect"]
    out = [{"run_id": r["run_id"], "flags": r.get("quality_flags") or []} for r in rows if r.get("quality") == "suspect"]
    return kept, out


def run_events(view, run_id: str) -> dict:
    """`events --json`: a processed run's avalanche catalog at a version (CONTRACT.md):
    {"run_id", "events": [...]} in time order, null where not measurable."""
    from ..analysis.events import events_from_columns
    from ..errors import NotFoundError

    g = layout.run_group(view.root, run_id)
    if "products" not in g or "series" not in g["products"]:
        raise NotFoundError(f"run {run_id!r} has not been processed yet (heaparchive process {run_id})")
    cols = layout.read_events(g)
    if cols is None:
        raise NotFoundError(f"run {run_id!r} has no event catalog: it was processed before the catalog existed "
                            f"(heaparchive process {run_id})")
    return {"run_id": run_id, "events": events_from_columns(cols)}


def events_over_runs(view, where: str | None = None) -> list[dict]:
    """The catalog rows (`--where`) of the processed runs that have an event catalog,
    each with its `events` (for the statistics over runs)."""
    out = []
    for row in catalog(view.root, where):
        g = layout.run_group(view.root, row["run_id"])
        cols = layout.read_events(g) if row["processed"] else None
        if cols is not None:
            from ..analysis.events import events_from_columns

            out.append({**row, "events": events_from_columns(cols)})
    return out


def variable_series(view, rows: list[dict]) -> dict:
    """The measured series (t, X, h) of the processed variable-h runs among `rows`, for Fig. 5."""
    from ..errors import NotFoundError

    out = {}
    for r in rows:
        if r.get("mode") == "variable" and r.get("processed"):
            try:
                out[r["run_id"]] = run_products(view, r["run_id"])["series"]
            except NotFoundError:
                continue
    return out


#: the cell length when no run states one (the paper's cell)
DEFAULT_LENGTH_CM = 28.0


def cell_length_cm(rows: list[dict]) -> float:
    """The open end of a comparison: the shortest cell among the runs compared."""
    lengths = [float(r["cell_length_cm"]) for r in rows if r.get("cell_length_cm") is not None]
    return min(lengths) if lengths else DEFAULT_LENGTH_CM
