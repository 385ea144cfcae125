"""The fixed (per-run, not per-frame) steps of one run, timed in-process (docs/benchmarks.md).

    PYTHONPATH=src python scripts/bench_fixed.py SCENE_DIR [SCENE_DIR ...] [--repeat 5]

SCENE_DIR holds a video (run.avi/.mkv/.mp4) and its run.json, as `heaparchive synth` and the bench's
scene cache write them. After one warm-up (numba's cache loads), the median over --repeat of:
the calibration's frames read, the empty-cell picture, `calibrate_frame` (of which the coarse line
search), the late "sand" frame read, the reference's median and MAD, the sand frame's polarity and
repair; and when --archive ARCHIVE --run RUN_ID are given, the analysis of the run's stored measure and
the commit of its products (`commit_s` of a forced `process` of the run, which adds a snapshot).
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
from pathlib import Path

import numpy as np


def _video(d: Path) -> Path:
    for ext in (".avi", ".mkv", ".mp4"):
        if (d / f"run{ext}").is_file():
            return d / f"run{ext}"
    raise SystemExit(f"{d}: no run.avi, run.mkv or run.mp4")


def _steps(d: Path) -> dict[str, float]:
    from heaparchive import calibrate as cal_mod
    from heaparchive.inputs.video import probe, read_frames
    from heaparchive.measure import calibration
    from heaparchive.measure.background import BackgroundModel
    from heaparchive.pipeline import stages
    from heaparchive.pipeline.spec import load_spec

    vid, meta, spec = _video(d), json.loads((d / "run.json").read_text()), load_spec("standard")
    info = probe(vid)
    coarse = []
    inner = calibration._coarse_line

    def timed_coarse(*a, **k):
        t = time.perf_counter()
        try:
            return inner(*a, **k)
        finally:
            coarse.append(time.perf_counter() - t)

    out: dict[str, float] = {}
    t = time.perf_counter()
    first = [f for _, f in read_frames(vid, info, 0, stages._n_background(info, spec))]
    out["first frames read"] = time.perf_counter() - t
    t = time.perf_counter()
    empty = cal_mod.empty_cell_frame(first)
    out["empty-cell picture"] = time.perf_counter() - t
    calibration._coarse_line = timed_coarse
    try:
        t = time.perf_counter()
        cal_mod.calibrate_frame(empty, meta)
        out["calibrate_frame"] = time.perf_counter() - t
    finally:
        calibration._coarse_line = inner
    out["  of which the coarse line search"] = sum(coarse)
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


def _commit(archive: str, run_id: str) -> float:
    from heaparchive.pipeline.process import process
    from heaparchive.pipeline.spec import load_spec

    [rep] = process(archive, [run_id], load_spec("standard"), force=True, keep_going=False)
    return float(rep.timings["commit_s"])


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
        print(f"{rid}: commit {1e3 * statistics.median(_commit(args.archive, rid) for _ in range(args.repeat)):.1f} ms")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
