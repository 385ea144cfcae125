"""Decode a heaparchive.synth video with PyAV and run the measure kernels and
the transition analysis on it, the way a pipeline would (test helper)."""

from __future__ import annotations

import json
from pathlib import Path

import av
import numpy as np

from heaparchive.analysis.transition import analyze_transition
from heaparchive.measure import BackgroundModel, CellGeometry, measure_frames


def decode(path: Path) -> tuple[np.ndarray, np.ndarray]:
    frames, times = [], []
    with av.open(str(path)) as c:
        for f in c.decode(video=0):
            frames.append(f.to_ndarray(format="gray"))
            times.append(float(f.time))
    return np.array(times), np.stack(frames)


def measure_run(video: Path, meta_path: Path, chunk: int = 96):
    meta = json.loads(Path(meta_path).read_text())
    geo = CellGeometry.from_metadata(meta)
    t, frames = decode(video)
    fps = float(meta["camera"].get("fps") or 1.0 / np.median(np.diff(t)))
    n_bg = max(3, int(round(0.5 * fps)))
    bg = BackgroundModel.from_frames(frames[:n_bg], geo, sand_frame=frames[-1])
    parts = [measure_frames(frames[i : i + chunk], geo, bg) for i in range(0, len(frames), chunk)]
    series = {k: np.concatenate([p[k] for p in parts]) for k in ("area", "X", "theta", "apex")}
    res = analyze_transition(t, series["area"], series["X"], series["theta"],
                             length_cm=geo.length_cm)
    return t, series, res, bg
