"""Per-frame cost of the measure kernels against decode-only (run by hand):

    .venv/bin/python tests/measure/bench_kernel.py [WIDTH HEIGHT CODEC SECONDS]

CPU time (process_time: robust to a busy machine). Decodes a synthetic
video with PyAV (gray), once alone, once feeding
measure_frames in chunks of CHUNK frames right after decoding (frames still
in cache), single-threaded OpenCV."""

from __future__ import annotations

import json
import sys
import tempfile
import time
from pathlib import Path

import av
import cv2
import numpy as np

from heaparchive.measure import BackgroundModel, CellGeometry, measure_frames
from heaparchive.synth import generate


CHUNK = 8


def main() -> None:
    W, H = (int(sys.argv[1]), int(sys.argv[2])) if len(sys.argv) > 2 else (1024, 768)
    codec = sys.argv[3] if len(sys.argv) > 3 else "mjpeg"
    dur = float(sys.argv[4]) if len(sys.argv) > 4 else 20.0
    cv2.setNumThreads(1)
    out = Path(tempfile.mkdtemp())
    res = generate(out, width_px=W, height_px=H, fps=30, codec=codec, duration_s=dur)
    meta = json.loads(res.meta.read_text())
    geo = CellGeometry.from_metadata(meta)

    def frames():
        with av.open(str(res.video)) as c:
            c.streams.video[0].thread_type = "NONE"
            for f in c.decode(video=0):
                yield f.to_ndarray(format="gray")

    t0 = time.process_time()
    n = sum(1 for _ in frames())
    t_dec = time.process_time() - t0
    it = frames()
    first = [next(it) for _ in range(15)]
    all_frames = list(frames())
    bg = BackgroundModel.from_frames(np.stack(first), geo, sand_frame=all_frames[-1])
    del all_frames
    t0 = time.process_time()
    buf = []
    t_meas = 0.0
    for fr in frames():
        buf.append(fr)
        if len(buf) == CHUNK:
            t1 = time.process_time()
            measure_frames(buf, geo, bg)
            t_meas += time.process_time() - t1
            buf = []
    if buf:
        t1 = time.process_time()
        measure_frames(buf, geo, bg)
        t_meas += time.process_time() - t1
    t_all = time.process_time() - t0
    print(f"{W}x{H} {codec}: {n} frames; decode-only {t_dec / n * 1e3:.3f} ms/frame; "
          f"measure {t_meas / n * 1e3:.3f} ms/frame; decode+measure {t_all / n * 1e3:.3f} ms/frame "
          f"= {t_all / t_dec:.2f} x decode-only")


if __name__ == "__main__":
    main()
