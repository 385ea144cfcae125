"""Time per rendered synth frame (run by hand, not a test):

    .venv/bin/python tests/synth/bench_render.py [WIDTH HEIGHT FRAMES]

Renders FRAMES frames of the default scene in the staircase regime (5 s after
t_c: flowing layer, jet and container drawn) and prints the wall time per
frame (perf_counter, the median of 5 rounds)."""

from __future__ import annotations

import sys
import time

import numpy as np

from heaparchive.synth import Layout, SceneParams
from heaparchive.synth.render import Renderer
from heaparchive.synth.truth import build_model, rng_for


def main() -> None:
    W, H = (int(sys.argv[1]), int(sys.argv[2])) if len(sys.argv) > 2 else (640, 480)
    n = int(sys.argv[3]) if len(sys.argv) > 3 else 20
    p = SceneParams(width_px=W, height_px=H)
    m = build_model(p)
    lay = Layout.for_params(p)
    r = Renderer(p, lay, rng_for(0, "static"), rng_for(0, "dynamic"))
    x = lay.column_x_cm()
    t = m.kin.t_c + 5.0
    heights, st, _ = m.kin.profile(t, x)
    fd = m.kin.flow_depth(st, x)[0]
    rounds = []
    for _ in range(5):
        t0 = time.perf_counter()
        for _ in range(n):
            r.frame(heights, flow_depth_cm=fd, container_cm=float(m.container(t)), t_video=t,
                    jet_head_cm=0.0, outflow=False)
        rounds.append((time.perf_counter() - t0) / n)
    print(f"{W}x{H}: {np.median(rounds) * 1e3:.2f} ms per rendered frame (median of 5 rounds of {n})")


if __name__ == "__main__":
    main()
