"""Stress study of the transition detection: how the errors of X_c, t_c,
theta_s and F_in grow when the video gets worse, one stress axis at a time.

Each case is a seeded synthetic scene (`heaparchive.synth.generate`) that
differs from a realistic base in one parameter only; it is ingested into its
own archive and processed with the standard pipeline, and the summary is
compared with the scene's truth. Axes (SceneParams fields):

* ``noise``           sensor noise std, grey levels
* ``frame_jitter_s``  std of the capture-time jitter of each frame (s; the
                      generator clips it to +-0.49 frame intervals)
* ``drop_frames``     fraction of captured frames the camera drops
* ``light_drift``     relative brightness change per minute
* ``drop_frames_pts`` (optional, not in the default levels of the four
                      axes above but in `DEFAULT_LEVELS`) the same dropped
                      frames, re-muxed into MKV with the true capture times
                      as packet timestamps and without ``camera.fps`` in the
                      metadata: what a real variable-frame-rate container
                      gives the probe

::

    from heaparchive.study.stress import stress_table, format_table
    rows = stress_table({"noise": [0, 8, 16]}, seeds=(0,), workdir="/tmp/st")
    print(format_table(rows))

or ``heaparchive study stress OUTDIR [--quick] [--jobs N]`` (prints the
table, writes ``OUTDIR/stress.json``). See docs/stress.md for the results.
"""

from __future__ import annotations

import json
import os
import shutil
import statistics
import time
from collections.abc import Callable, Iterable
from concurrent.futures import ProcessPoolExecutor, as_completed
from multiprocessing import get_context
from pathlib import Path
from typing import Any

from .runner import ERROR_KEYS, TARGETS, LogFn, attempt, log_stderr, run_case, scene_errors, write_outputs

__all__ = ["DEFAULT_BASE", "DEFAULT_LEVELS", "QUICK_BASE", "QUICK_LEVELS", "TARGETS", "AXES",
           "stress_table", "aggregate", "format_table", "run_stress"]

#: the stress axes in table order (``drop_frames_pts`` is the VFR control of ``drop_frames``)
AXES = ("noise", "frame_jitter_s", "drop_frames", "light_drift", "drop_frames_pts")

#: realistic base scene: the paper's example run (F = 2.68 cm^2/s, h = 1.5 cm),
#: 640x480 at 30 fps, MJPEG, noise 4 grey levels, no other stress
DEFAULT_BASE: dict[str, Any] = dict(mode="fixed", F_cm2_s=2.68, h_cm=1.5, codec="mjpeg", width_px=640,
                                    height_px=480, fps=30.0, noise=4.0, frame_jitter_s=0.0,
                                    drop_frames=0.0, light_drift=0.0)
QUICK_BASE: dict[str, Any] = {**DEFAULT_BASE, "width_px": 320, "height_px": 240}

#: from a perfect camera up to clearly beyond what a real rig produces
DEFAULT_LEVELS: dict[str, list[float]] = {
    "noise": [0, 2, 4, 6, 8, 10, 12, 14, 16, 24],
    "frame_jitter_s": [0, 0.001, 0.002, 0.005, 0.01, 0.02],
    "drop_frames": [0, 0.005, 0.01, 0.02, 0.05, 0.1],
    "light_drift": [0, 0.02, 0.05, 0.1, 0.2, 0.3, -0.3],
    "drop_frames_pts": [0, 0.01, 0.05, 0.1],
}
QUICK_LEVELS: dict[str, list[float]] = {
    "noise": [0, 4, 8, 16],
    "frame_jitter_s": [0, 0.002, 0.01, 0.02],
    "drop_frames": [0, 0.01, 0.05, 0.1],
    "light_drift": [0, 0.05, 0.15, 0.3],
    "drop_frames_pts": [0, 0.01, 0.05, 0.1],
}


# ------------------------------------------------------------------ one case
def _check_axis(axis: str) -> None:
    if axis not in AXES:
        raise ValueError(f"stress: unknown axis {axis!r}; expected one of {', '.join(AXES)}")


def _scene_params(base: dict, axis: str, level: float, seed: int) -> dict:
    _check_axis(axis)
    field = "drop_frames" if axis == "drop_frames_pts" else axis
    return {**base, field: float(level), "seed": int(seed)}


def _case(job: dict) -> dict:
    """One row (a top-level function so a process pool can run it)."""
    row: dict[str, Any] = {"axis": job["axis"], "level": job["level"], "seed": job["seed"]}
    found, truth, error, wall = attempt(lambda: run_case(job["params"], Path(job["dir"]), pts=job["pts"]),
                                        Path(job["dir"]), keep=job["keep"])
    row.update(scene_errors(found, truth))
    if error is None:
        row["regime"] = found.get("regime")
        row["truth"] = {k: truth.get(k) for k in ("X_c_cm", "t_c_s", "theta_s_deg", "F_in_cm2_s", "regime")}
        row["found"] = {k: found.get(k) for k in ("X_c_cm", "t_c_s", "theta_s_deg", "F_in_cm2_s", "regime",
                                                  "t0_video_s")}
    else:
        row["regime"] = None
    row["error"] = error
    row["wall_s"] = round(wall, 2)
    return row


# --------------------------------------------------------------------- table
def _plan(levels: dict[str, list[float]], seeds: list[int], base: dict, work: Path,
          keep: bool) -> tuple[dict[str, dict], list[tuple[str, float, int, str]]]:
    """The distinct cases (by scene) and the rows in table order, each naming its case."""
    jobs_by_key: dict[str, dict] = {}
    order: list[tuple[str, float, int, str]] = []
    for axis, lv in levels.items():
        for level in lv:
            for seed in seeds:
                params = _scene_params(base, axis, level, seed)
                pts = axis == "drop_frames_pts"
                key = json.dumps([params, pts], sort_keys=True)
                if key not in jobs_by_key:
                    name = f"{axis}-{level:g}-s{seed}"
                    jobs_by_key[key] = dict(axis=axis, level=float(level), seed=seed, params=params, pts=pts,
                                            dir=str(work / name), keep=keep)
                order.append((axis, float(level), seed, key))
    return jobs_by_key, order


def _run_cases(todo: list[tuple[str, dict]], jobs: int, note: Callable[[int, dict], None]) -> dict[str, dict]:
    """Each case's row by its key, run in `jobs` spawned processes (in this one when 1)."""
    done: dict[str, dict] = {}
    if jobs <= 1:
        for i, (key, job) in enumerate(todo, 1):
            done[key] = _case(job)
            note(i, done[key])
    else:
        with ProcessPoolExecutor(max_workers=jobs, mp_context=get_context("spawn")) as ex:
            futs = {ex.submit(_case, job): key for key, job in todo}
            for i, fut in enumerate(as_completed(futs), 1):
                done[futs[fut]] = fut.result()
                note(i, done[futs[fut]])
    return done


def stress_table(levels: dict[str, list[float]] | None = None, *, seeds: Iterable[int] = (0, 1),
                 base: dict | None = None, workdir: str | Path, jobs: int = 1, keep: bool = False,
                 log: LogFn | None = None) -> list[dict]:
    """Run every (axis, level, seed) case and return one row each:
    ``{axis, level, seed, X_c_rel_err, t_c_err_s, theta_s_err_deg,
    F_in_rel_err, regime_ok}`` (signed errors; plus ``regime``, ``truth``,
    ``found``, ``error``, ``wall_s``).

    `levels` maps an axis of `AXES` to its levels (default `DEFAULT_LEVELS`);
    `base` holds `SceneParams` fields laid over `DEFAULT_BASE` (e.g.
    ``{"width_px": 320, "height_px": 240}``); every case is that scene with
    only the axis' field changed. Identical
    scenes (level 0 of several axes is the base itself) are run once. Cases
    run in `jobs` processes; each case's files live in its own folder under
    `workdir` and are removed afterwards unless `keep`. A case the pipeline
    fails on gives a row with ``error`` set, None errors and
    ``regime_ok`` False. With ``jobs > 1`` the workers are spawned
    processes, so a script calling this must guard its top level with
    ``if __name__ == "__main__":``.
    """
    levels = DEFAULT_LEVELS if levels is None else levels
    base = {**DEFAULT_BASE, **(base or {})}
    seeds = [int(s) for s in seeds]
    work = Path(workdir)
    work.mkdir(parents=True, exist_ok=True)
    for axis in levels:
        _check_axis(axis)
    jobs_by_key, order = _plan(levels, seeds, base, work, keep)
    todo = list(jobs_by_key.items())
    log = log or (lambda _m: None)
    n = len(todo)

    def note(i: int, row: dict) -> None:
        msg = row["error"] or "  ".join(
            f"{k}={row[k]:+.4f}" if row[k] is not None else f"{k}=-" for k in ERROR_KEYS)
        log(f"[{i}/{n}] {row['axis']}={row['level']:g} seed={row['seed']} ({row['wall_s']:.0f} s): {msg}")

    done = _run_cases(todo, jobs, note)
    rows = []
    for axis, level, seed, key in order:
        r = dict(done[key])
        r.update(axis=axis, level=level, seed=seed)
        rows.append(r)
    return rows


def _agg(vals: list[float | None]) -> tuple[float | None, float | None, int]:
    a = [abs(v) for v in vals if v is not None]
    if not a:
        return None, None, len(vals)
    return statistics.median(a), max(a), len(vals) - len(a)


def aggregate(rows: list[dict]) -> list[dict]:
    """Per (axis, level), in first-seen order: n, regime_ok count, failures,
    and median / max of |error| per quantity (None when nothing to compare;
    ``missing`` counts the rows without that quantity)."""
    groups: dict[tuple[str, float], list[dict]] = {}
    for r in rows:
        groups.setdefault((r["axis"], float(r["level"])), []).append(r)
    out = []
    for (axis, level), rs in groups.items():
        g: dict[str, Any] = {"axis": axis, "level": level, "n": len(rs),
                             "regime_ok": sum(bool(r.get("regime_ok")) for r in rs),
                             "failed": sum(1 for r in rs if r.get("error"))}
        for k in ERROR_KEYS:
            med, mx, missing = _agg([r.get(k) for r in rs])
            g[k] = {"median": med, "max": mx, "missing": missing}
        g["within_targets"] = (g["regime_ok"] == g["n"] and all(
            g[k]["max"] is not None and g[k]["missing"] == 0 and g[k]["max"] <= TARGETS[k] for k in ERROR_KEYS))
        out.append(g)
    return out


_SCALE = {"X_c_rel_err": 100.0, "t_c_err_s": 1.0, "theta_s_err_deg": 1.0, "F_in_rel_err": 100.0}
_FMT = {"X_c_rel_err": "{:.2f}", "t_c_err_s": "{:.3f}", "theta_s_err_deg": "{:.2f}", "F_in_rel_err": "{:.2f}"}
_HEAD = ["axis", "level", "regime", "X_c % med", "max", "t_c s med", "max", "theta deg med", "max",
         "F_in % med", "max"]


def _cells(g: dict) -> list[str]:
    """One aggregate's cells: a max beyond the target (or a quantity missing) marked ``*``."""
    cells = [g["axis"], f"{g['level']:g}", f"{g['regime_ok']}/{g['n']}"]
    for k in ERROR_KEYS:
        med, mx = g[k]["median"], g[k]["max"]
        if med is None:
            cells += ["-", "-"]
            continue
        bad = mx > TARGETS[k] or g[k]["missing"]
        cells += [_FMT[k].format(med * _SCALE[k]), _FMT[k].format(mx * _SCALE[k]) + ("*" if bad else " ")]
    return cells


def format_table(rows: list[dict]) -> str:
    """Text table per (axis, level): regime right / cases, then median and max
    of |error| for X_c (%), t_c (s), theta_s (deg) and F_in (%). A max beyond
    the pipeline's target is marked ``*``; ``-`` is nothing to compare (no
    transition found, or the case failed)."""
    lines = [(_cells(g), f"  {g['failed']} failed" if g["failed"] else "") for g in aggregate(rows)]
    widths = [max(len(r[i]) for r in [_HEAD] + [c for c, _ in lines]) for i in range(len(_HEAD))]

    def row(cells):
        return "  ".join(c.ljust(w) if i < 2 else c.rjust(w) for i, (c, w) in enumerate(zip(cells, widths)))
    out = [row(_HEAD), row(["-" * w for w in widths])]
    prev = None
    for cells, note in lines:
        if prev is not None and cells[0] != prev:
            out.append("")
        prev = cells[0]
        out.append(row(cells) + note)
    tgt = (f"targets: X_c {TARGETS['X_c_rel_err']:.0%}, t_c {TARGETS['t_c_err_s']:g} s, "
           f"theta_s {TARGETS['theta_s_err_deg']:g} deg, F_in {TARGETS['F_in_rel_err']:.0%}; "
           "* = max beyond target (or a quantity missing)")
    return "\n".join(out + ["", tgt])


# ------------------------------------------------------------ the whole study
def run_stress(outdir: str | Path, *, quick: bool = False, seeds: list[int] | None = None, jobs: int = 1,
               keep: bool = False, log: LogFn | None = log_stderr) -> str:
    """The study into `outdir`: ``stress.json`` (every case: signed errors,
    truth, result; the aggregate and the table), ``stress.txt`` (the table)
    and, with `keep`, each case's scene and archive under ``work/``. `quick`:
    4 levels per axis, 320x240 scenes, seed 0 unless `seeds` (default 0, 1).
    Returns the table."""
    out = Path(outdir)
    out.mkdir(parents=True, exist_ok=True)
    levels = QUICK_LEVELS if quick else DEFAULT_LEVELS
    base = QUICK_BASE if quick else DEFAULT_BASE
    seeds = [int(s) for s in seeds] if seeds else ([0] if quick else [0, 1])
    t = time.perf_counter()
    rows = stress_table(levels, seeds=seeds, base=base, workdir=out / "work", jobs=jobs, keep=keep, log=log)
    table = format_table(rows)
    doc = {"base": base, "levels": levels, "seeds": seeds, "targets": TARGETS, "cpus": os.cpu_count(),
           "wall_s": round(time.perf_counter() - t, 1), "rows": rows, "aggregate": aggregate(rows),
           "table": table}
    write_outputs(out, "stress", doc, table, table_ext="txt", allow_nan=False)
    if not keep:
        shutil.rmtree(out / "work", ignore_errors=True)
    return table
