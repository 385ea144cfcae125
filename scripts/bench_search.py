"""Per-frame CPU of the surface search: the full coarse image (`_scan.raw_frame`) against the one built
below the recent frames' surface (`_tracked`), on the first frames of a scene, and that both give the
same heights (docs/benchmarks.md, "Issue 17, second round").

    PYTHONPATH=src python scripts/bench_search.py SCENE_DIR [--frames 3000]

SCENE_DIR holds one video and its metadata JSON: a scene of `heaparchive bench`'s cache
(bench-out/cache/scenes/NAME-HASH) or a `heaparchive synth` output folder. Frames are decoded
single-threaded into memory first; the searches are timed on them in batches of 16 (best of 3, CPU
time), the tracked one with its state carried from batch to batch as a pipeline task carries it.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from heaparchive.inputs.video import probe, read_frames
from heaparchive.measure import BackgroundModel, CellGeometry, MeasureParams
from heaparchive.measure.surface import SearchState, _raw_batch, _raw_batch_full, make_plan

VIDEO_SUFFIXES = (".avi", ".mkv", ".mp4", ".mov")


def _scene(folder: Path) -> tuple[Path, dict]:
    videos = [p for p in sorted(folder.iterdir()) if p.suffix.lower() in VIDEO_SUFFIXES]
    metas = [p for p in sorted(folder.glob("*.json")) if not p.name.endswith((".truth.json", "done.json"))]
    if len(videos) != 1 or len(metas) != 1:
        raise SystemExit(f"{folder}: expected one video and one metadata JSON, found {len(videos)} and {len(metas)}")
    return videos[0], json.loads(metas[0].read_text())


def _best_cpu(fn, rois: list, repeat: int = 3) -> tuple[float, np.ndarray]:
    best, out = float("inf"), None
    for _ in range(repeat):
        t = time.process_time()
        out = np.concatenate([fn(rois[i:i + 16]) for i in range(0, len(rois), 16)])
        best = min(best, time.process_time() - t)
    return best, out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scene", type=Path)
    ap.add_argument("--frames", type=int, default=3000)
    a = ap.parse_args()
    video, meta = _scene(a.scene)
    info = probe(video)
    geo = CellGeometry.from_metadata(meta)
    frames = [f.copy() for _, f in read_frames(video, info, 0, a.frames, threads=1)]
    n = len(frames)
    bg = BackgroundModel.from_frames(np.stack(frames[:9]), geo, sand_frame=frames[-1])
    params = MeasureParams()
    plan = make_plan(bg, params)
    rois = [geo.orient(f) for f in frames]
    full_s, full = _best_cpu(lambda b: _raw_batch_full(b, bg, params, plan), rois)
    state = SearchState()
    tracked_s, tr = _best_cpu(lambda b: _raw_batch(b, bg, params, plan, state), rois)
    counted = SearchState()  # untimed: the share of the coarse image each frame builds
    frac = []
    for r in rois:
        _raw_batch([r], bg, params, plan, counted)
        frac.append(float(counted.cols.sum()) / (plan.nyc * plan.nxc))
    frac = np.asarray(frac)
    print(f"{video.name}: {n} frames {info.width}x{info.height}, coarse factor {plan.factor}, "
          f"3x3 box {plan.blur3}")
    print(f"surface search, CPU per frame: full {1e6 * full_s / n:.1f} us, tracked {1e6 * tracked_s / n:.1f} us; "
          f"same heights: {np.array_equal(full, tr)}")
    print(f"cells built: mean {100 * frac.mean():.1f} %, p10 {100 * np.percentile(frac, 10):.1f} %, "
          f"p90 {100 * np.percentile(frac, 90):.1f} %; frames built in full {counted.full_frames} of {counted.frames}")


if __name__ == "__main__":
    main()
