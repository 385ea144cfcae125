"""The fixed (per-run, not per-frame) steps of one run, timed in-process (docs/benchmarks.md).

    PYTHONPATH=src python scripts/bench_fixed.py SCENE_DIR [SCENE_DIR ...] [--repeat 5]

SCENE_DIR holds one run, a video beside its metadata <stem>.json, as `heaparchive synth` and the bench's scene
cache write them. After one warm-up (numba's cache loads), the median over --repeat of:
the calibration's frames read, the empty-cell picture, `calibrate_frame` (of which the coarse line
search), the late "sand" frame read, the reference's median and MAD, the sand frame's polarity and
repair; and when --archive ARCHIVE --run RUN_ID are given, the analysis of the run's stored measure and
the commit of its products (`commit_s` of a forced `process` of the run, which adds a snapshot) and
its parts: the products' tree, the frame coordinate, the catalog entry, icechunk's commit.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
from pathlib import Path

import numpy as np


def _run(d: Path):
    """The folder's run (its video and metadata), found as `ingest` finds a folder's runs."""
    from heaparchive.operations.ingest.batch import find_runs

    found = [c for c in find_runs(d) if c.video is not None]
    if len(found) != 1:
        raise SystemExit(f"{d}: {len(found)} runs (a video beside its <stem>.json), not one")
    return found[0]


def _timed(parts: dict, owner, name: str, label: str):
    """Wrap `owner.name` so that its time is added to `parts[label]`; returns the original (None, and
    nothing wrapped, in a source tree without it: an older commit timed against this one)."""
    inner = getattr(owner, name, None)
    if inner is None:
        return None

    def timed(*a, **k):
        t = time.perf_counter()
        try:
            return inner(*a, **k)
        finally:
            parts[label] = parts.get(label, 0.0) + time.perf_counter() - t
    setattr(owner, name, timed)
    return inner


def _steps(d: Path) -> dict[str, float]:
    from heaparchive.camera import calibrate as cal_mod
    from heaparchive.inputs.video import probe, read_frames
    from heaparchive.measure import calibration
    from heaparchive.measure.background import BackgroundModel
    from heaparchive.pipeline import stages
    from heaparchive.pipeline.spec import load_spec

    run = _run(d)
    vid, meta, spec = run.video, json.loads(run.meta.read_text()), load_spec("standard")
    info = probe(vid)
    coarse: dict[str, float] = {}
    out: dict[str, float] = {}
    t = time.perf_counter()
    first = [f for _, f in read_frames(vid, info, 0, stages._n_background(info, spec))]
    out["first frames read"] = time.perf_counter() - t
    t = time.perf_counter()
    empty = cal_mod.empty_cell_frame(first)
    out["empty-cell picture"] = time.perf_counter() - t
    inner = _timed(coarse, calibration, "_coarse_line", "search")
    try:
        t = time.perf_counter()
        cal_mod.calibrate_frame(empty, meta)
        out["calibrate_frame"] = time.perf_counter() - t
    finally:
        calibration._coarse_line = inner
    out["  of which the coarse line search"] = coarse.get("search", 0.0)
    cal = stages.calibrate_run(vid, info, meta, spec)
    crop, geometry = stages.decode_crop(info, meta, spec, cal)
    n_bg = stages._n_background(info, spec)
    late_idx = max(n_bg, int(0.9 * (info.n_frames - 1)))
    t = time.perf_counter()
    late = next((stages._cut(f, None, cal.rectifier)
                 for _, f in read_frames(vid, info, late_idx, late_idx + 1, crop=crop)), None)
    out["late frame read"] = time.perf_counter() - t
    t = time.perf_counter()
    bg = BackgroundModel.from_frames(np.stack([stages._cut(f, crop, cal.rectifier) for f in cal.first]), geometry)
    out["reference median and MAD"] = time.perf_counter() - t
    t = time.perf_counter()
    bg.with_sand_frame(late)
    out["sand frame: polarity and repair"] = time.perf_counter() - t
    return out


def _analysis(archive: str, run_id: str) -> float:
    from heaparchive.archive import layout
    from heaparchive.archive.repo import Archive
    from heaparchive.pipeline import stages
    from heaparchive.pipeline.process import _read_measure
    from heaparchive.pipeline.spec import load_spec

    g = layout.run_group(Archive.open(archive).read().root, run_id)
    m, meta, rig = _read_measure(g), dict(g.attrs["metadata"]), layout.read_rig(g)
    t = time.perf_counter()
    stages.analyse(m, meta, rig, load_spec("standard"), fps=float(dict(g.attrs["video"])["fps"]))
    return time.perf_counter() - t


def _commit(archive: str, run_id: str) -> dict[str, float]:
    """A forced `process` of the run: its commit (`commit_s`) and, inside it, the products' tree, the
    frame coordinate's read, the catalog entry and icechunk's commit."""
    from heaparchive.archive import catalog, layout
    from heaparchive.archive.repo import Archive
    from heaparchive.pipeline.process import process
    from heaparchive.pipeline.spec import load_spec

    parts: dict[str, float] = {}
    wrapped = [(layout, "write_tree", "  the products' tree"), (layout, "frame_coordinate", "  the frame coordinate"),
               (catalog, "refresh_changed", "  the catalog entry"), (Archive, "_commit", "  icechunk's commit")]
    originals = [(owner, name, _timed(parts, owner, name, label)) for owner, name, label in wrapped]
    try:
        [rep] = process(archive, [run_id], load_spec("standard"), force=True, keep_going=False)
    finally:
        for owner, name, inner in originals:
            if inner is not None:
                setattr(owner, name, inner)
    return {"commit": float(rep.timings["commit_s"]), **parts}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scenes", nargs="*", type=Path)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--archive")
    ap.add_argument("--run", action="append", default=[], help="a processed run of --archive (repeatable)")
    args = ap.parse_args(argv)
    for d in args.scenes:
        _steps(d)  # warm-up: numba's cache loads, the OS's file cache
        rounds = [_steps(d) for _ in range(args.repeat)]
        print(d.name)
        for k in rounds[0]:
            print(f"  {k:36s} {1e3 * statistics.median(r[k] for r in rounds):7.1f} ms")
    for rid in args.run:
        _analysis(args.archive, rid)
        print(f"{rid}: analysis {1e3 * statistics.median(_analysis(args.archive, rid) for _ in range(args.repeat)):.1f} ms")
        _commit(args.archive, rid)
        rounds = [_commit(args.archive, rid) for _ in range(args.repeat)]
        for k in rounds[0]:
            print(f"{rid}: {k} {1e3 * statistics.median(r.get(k, 0.0) for r in rounds):.1f} ms")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
