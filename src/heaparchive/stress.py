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

    from heaparchive.stress import stress_table, format_table
    rows = stress_table({"noise": [0, 8, 16]}, seeds=(0,), workdir="/tmp/st")
    print(format_table(rows))

or ``python -m heaparchive.stress OUTDIR [--quick] [--jobs N]`` (prints the
table, writes ``OUTDIR/stress.json``). See docs/stress.md for the results.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import shutil
import statistics
import sys
import time
from collections.abc import Callable, Iterable
from concurrent.futures import ProcessPoolExecutor, as_completed
from fractions import Fraction
from multiprocessing import get_context
from pathlib import Path
from typing import Any

__all__ = ["DEFAULT_BASE", "DEFAULT_LEVELS", "QUICK_BASE", "QUICK_LEVELS", "TARGETS", "AXES",
           "stress_table", "format_table", "run_case", "scene_errors", "retime_with_pts", "main"]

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

#: accuracy targets of the pipeline (issue #2, tests/pipeline/test_accuracy.py)
TARGETS = {"X_c_rel_err": 0.03, "t_c_err_s": 0.5, "theta_s_err_deg": 0.75, "F_in_rel_err": 0.02}
ERROR_KEYS = tuple(TARGETS)

LogFn = Callable[[str], None]


# ------------------------------------------------------------------ one case
def _scene_params(base: dict, axis: str, level: float, seed: int) -> dict:
    if axis not in AXES:
        raise ValueError(f"stress: unknown axis {axis!r}; expected one of {', '.join(AXES)}")
    field = "drop_frames" if axis == "drop_frames_pts" else axis
    return {**base, field: float(level), "seed": int(seed)}


def retime_with_pts(video: Path, truth_path: Path, meta_path: Path, out_dir: Path) -> tuple[Path, Path]:
    """Re-mux a synthetic video into MKV whose packet timestamps are the true
    capture times (1 ms time base), and write a metadata copy without
    ``camera.fps`` (which would otherwise override the timestamps). Returns
    (video, metadata). The packets are copied, not re-encoded."""
    import av

    truth = json.loads(Path(truth_path).read_text())
    t0v = float(truth["params"]["t0_video_s"])
    t_cap = [t0v + float(t) for t in truth["series"]["t"]]
    out_dir.mkdir(parents=True, exist_ok=True)
    out_video = out_dir / (Path(video).stem + ".mkv")
    tb = Fraction(1, 1000)
    with av.open(str(video)) as src, av.open(str(out_video), "w", format="matroska") as dst:
        s_in = src.streams.video[0]
        s_out = dst.add_stream_from_template(s_in)
        s_out.time_base = tb
        i = 0
        for pkt in src.demux(s_in):
            if pkt.size == 0:
                continue
            if i >= len(t_cap):
                raise ValueError(f"retime: {video} has more packets than truth frames ({len(t_cap)})")
            pkt.stream = s_out
            pkt.time_base = tb
            pkt.pts = pkt.dts = int(round(t_cap[i] * 1000))
            pkt.duration = None
            dst.mux(pkt)
            i += 1
        if i != len(t_cap):
            raise ValueError(f"retime: {video} has {i} packets for {len(t_cap)} truth frames")
    meta = json.loads(Path(meta_path).read_text())
    meta.get("camera", {}).pop("fps", None)
    out_meta = out_dir / Path(meta_path).name
    out_meta.write_text(json.dumps(meta, indent=2))
    return out_video, out_meta


def run_case(params: dict, workdir: str | Path, *, pts: bool = False, stem: str = "run",
             spec: str = "standard", transform=None) -> tuple[dict, dict]:
    """Generate one scene in `workdir`, ingest and process it; returns
    (found summary, truth summary). With `pts` the video is first re-muxed
    with the true capture times (`retime_with_pts`); `transform(video, workdir)`
    returns another video made from the scene's (e.g. `camera_effects.apply_effect`)."""
    from heaparchive.ingest import ingest
    from heaparchive.pipeline.process import process
    from heaparchive.pipeline.spec import load_spec
    from heaparchive.synth import generate

    d = Path(workdir)
    res = generate(d / "scene", stem=stem, **params)
    truth = json.loads(res.truth.read_text())["summary"]
    video, meta = res.video, res.meta
    if pts:
        video, meta = retime_with_pts(res.video, res.truth, res.meta, d / "vfr")
    if transform is not None:
        video = transform(video, d)
    ing = ingest(d / "arch", video, meta, res.rig_log)
    [rep] = process(d / "arch", [ing.run_id], load_spec(spec), keep_going=False)
    return dict(rep.summary), truth


def scene_errors(found: dict | None, truth: dict) -> dict:
    """Signed errors (found - truth; relative for X_c and F_in) and whether the
    regime is right. An error is None when there is nothing to compare (no
    transition in the truth or in the result)."""
    e: dict[str, Any] = {k: None for k in ERROR_KEYS}
    if found is None:
        e["regime_ok"] = False
        return e
    e["regime_ok"] = found.get("regime") == truth["regime"]
    if truth["regime"] == "intermittent" and found.get("X_c_cm") is not None:
        e["X_c_rel_err"] = found["X_c_cm"] / truth["X_c_cm"] - 1.0
        if found.get("t_c_s") is not None:
            e["t_c_err_s"] = found["t_c_s"] - truth["t_c_s"]
        if found.get("theta_s_deg") is not None and truth.get("theta_s_deg") is not None:
            e["theta_s_err_deg"] = found["theta_s_deg"] - truth["theta_s_deg"]
    if found.get("F_in_cm2_s") is not None:
        e["F_in_rel_err"] = found["F_in_cm2_s"] / truth["F_in_cm2_s"] - 1.0
    return {k: (None if isinstance(v, float) and not math.isfinite(v) else v) for k, v in e.items()}


def _case(job: dict) -> dict:
    """One row (a top-level function so a process pool can run it)."""
    axis, level, seed = job["axis"], job["level"], job["seed"]
    d = Path(job["dir"])
    t = time.perf_counter()
    row: dict[str, Any] = {"axis": axis, "level": level, "seed": seed}
    try:
        found, truth = run_case(job["params"], d, pts=job["pts"])
        row.update(scene_errors(found, truth))
        row["regime"] = found.get("regime")
        row["truth"] = {k: truth.get(k) for k in ("X_c_cm", "t_c_s", "theta_s_deg", "F_in_cm2_s", "regime")}
        row["found"] = {k: found.get(k) for k in ("X_c_cm", "t_c_s", "theta_s_deg", "F_in_cm2_s", "regime",
                                                  "t0_video_s")}
        row["error"] = None
    except Exception as exc:  # a case the pipeline cannot analyse is a result, not a crash
        row.update(scene_errors(None, {}))
        row["regime"] = None
        row["error"] = f"{type(exc).__name__}: {exc}"
    finally:
        if not job["keep"]:
            shutil.rmtree(d, ignore_errors=True)
    row["wall_s"] = round(time.perf_counter() - t, 2)
    return row


def _stderr(msg: str) -> None:
    sys.stderr.write(msg + "\n")
    sys.stderr.flush()


# --------------------------------------------------------------------- table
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
        if axis not in AXES:
            raise ValueError(f"stress: unknown axis {axis!r}; expected one of {', '.join(AXES)}")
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
    todo = list(jobs_by_key.items())
    done: dict[str, dict] = {}
    log = log or (lambda _m: None)
    n = len(todo)

    def note(i: int, row: dict) -> None:
        msg = row["error"] or "  ".join(
            f"{k}={row[k]:+.4f}" if row[k] is not None else f"{k}=-" for k in ERROR_KEYS)
        log(f"[{i}/{n}] {row['axis']}={row['level']:g} seed={row['seed']} ({row['wall_s']:.0f} s): {msg}")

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


def format_table(rows: list[dict]) -> str:
    """Text table per (axis, level): regime right / cases, then median and max
    of |error| for X_c (%), t_c (s), theta_s (deg) and F_in (%). A max beyond
    the pipeline's target is marked ``*``; ``-`` is nothing to compare (no
    transition found, or the case failed)."""
    scale = {"X_c_rel_err": 100.0, "t_c_err_s": 1.0, "theta_s_err_deg": 1.0, "F_in_rel_err": 100.0}
    fmt = {"X_c_rel_err": "{:.2f}", "t_c_err_s": "{:.3f}", "theta_s_err_deg": "{:.2f}", "F_in_rel_err": "{:.2f}"}
    head = ["axis", "level", "regime", "X_c % med", "max", "t_c s med", "max", "theta deg med", "max",
            "F_in % med", "max"]
    lines = []
    for g in aggregate(rows):
        cells = [g["axis"], f"{g['level']:g}", f"{g['regime_ok']}/{g['n']}"]
        for k in ERROR_KEYS:
            med, mx = g[k]["median"], g[k]["max"]
            if med is None:
                cells += ["-", "-"]
                continue
            bad = mx > TARGETS[k] or g[k]["missing"]
            cells += [fmt[k].format(med * scale[k]), fmt[k].format(mx * scale[k]) + ("*" if bad else " ")]
        lines.append((cells, f"  {g['failed']} failed" if g["failed"] else ""))
    widths = [max(len(r[i]) for r in [head] + [c for c, _ in lines]) for i in range(len(head))]
    def row(cells):
        return "  ".join(c.ljust(w) if i < 2 else c.rjust(w) for i, (c, w) in enumerate(zip(cells, widths)))
    out = [row(head), row(["-" * w for w in widths])]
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


# ----------------------------------------------------------------------- CLI
def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m heaparchive.stress",
                                 description="Stress study of the transition detection (see docs/stress.md).")
    ap.add_argument("outdir", help="folder for stress.json, stress.txt and the (temporary) scenes")
    ap.add_argument("--quick", action="store_true",
                    help="4 levels per axis, one seed, 320x240 scenes (a few minutes)")
    ap.add_argument("--seeds", default=None, help="comma-separated seeds (default 0,1; --quick: 0)")
    ap.add_argument("--jobs", type=int, default=1, help="cases run in parallel (default 1)")
    ap.add_argument("--keep", action="store_true", help="keep each case's scene and archive")
    a = ap.parse_args(argv)
    out = Path(a.outdir)
    out.mkdir(parents=True, exist_ok=True)
    levels = QUICK_LEVELS if a.quick else DEFAULT_LEVELS
    base = QUICK_BASE if a.quick else DEFAULT_BASE
    seeds = [int(s) for s in a.seeds.split(",")] if a.seeds else ([0] if a.quick else [0, 1])
    t = time.perf_counter()
    rows = stress_table(levels, seeds=seeds, base=base, workdir=out / "work", jobs=a.jobs, keep=a.keep,
                        log=_stderr)
    table = format_table(rows)
    doc = {"base": base, "levels": levels, "seeds": seeds, "targets": TARGETS, "cpus": os.cpu_count(),
           "wall_s": round(time.perf_counter() - t, 1), "rows": rows, "aggregate": aggregate(rows),
           "table": table}
    (out / "stress.json").write_text(json.dumps(doc, indent=1, allow_nan=False) + "\n")
    (out / "stress.txt").write_text(table + "\n")
    if not a.keep:
        shutil.rmtree(out / "work", ignore_errors=True)
    print(table)
    return 0


if __name__ == "__main__":
    sys.exit(main())
