"""Noisy, pixel-quantised per-frame series from the synthetic truth (no
rendering), analysed as the pipeline would: shared by the uncertainty and
quality tests."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from heaparchive.analysis.transition import analyze_transition
from heaparchive.analysis.uncertainty import StderrInputs
from heaparchive.synth import simulate


@dataclass
class NoisyRun:
    truth: dict  # simulate(...)["summary"]
    series: dict  # noisy per-frame series on the video clock (t_video_s, area, X, theta, apex, h, container_cm)
    tr: dict  # analyze_transition(...).to_dict()
    meta: dict  # the run metadata's feed / cell / camera
    px_per_cm: float
    fps: float

    def inputs(self, **changes) -> StderrInputs:
        s = {**self.series, **changes}
        tr = changes.pop("tr", None) or self.tr
        h_cm = None
        if self.meta["feed"]["mode"] == "fixed":
            cont = (s["t_video_s"] - tr["t0_video_s"] >= 0)
            t_end = tr["t_c_s"] if tr["regime"] == "intermittent" else tr["t_end_s"]
            cont &= s["t_video_s"] - tr["t0_video_s"] <= t_end
            h_cm = float(np.nanmean(s["h"][cont]))
        return StderrInputs.from_series(s["t_video_s"], s["area"], s["X"], s["theta"], s["apex"], s["h"], tr=tr,
                                        px_per_cm=self.px_per_cm, fps=self.fps, h_cm=h_cm,
                                        container_cm=s["container_cm"])


def frame_size(ppc: float) -> tuple[int, int]:
    """An even frame size whose layout gives about `ppc` px/cm for a 28 cm cell."""
    w = int(math.ceil(ppc * 28 / 0.9 / 2)) * 2 + 2
    h = int(math.ceil(ppc * 20.5 / 0.89 / 2)) * 2 + 2
    return w, h


def _ar1(rng, n: int, sd: float, rho: float) -> np.ndarray:
    e = rng.normal(0.0, sd * math.sqrt(1 - rho * rho), n)
    out = np.empty(n)
    acc = rng.normal(0.0, sd)
    for i in range(n):
        acc = rho * acc + e[i]
        out[i] = acc
    return out


def noisy_series(truth_series: dict, ppc: float, rng, noise_px: float) -> dict:
    """Add measurement noise (X, apex: noise_px pixels; area: AR(1) noise of
    a few px^2 per column; theta: a pixel over the slope's length), then
    quantise X and apex to whole pixels."""
    s = {k: np.array([np.nan if v is None else v for v in vals], float) for k, vals in truth_series.items()}
    n = s["t"].size
    px = 1.0 / ppc
    grown = s["t"] > 0
    X = s["X"] + rng.normal(0, noise_px * px, n)
    X = np.where(grown, np.round(X * ppc) / ppc, 0.0)
    apex = np.where(grown, np.round((s["apex"] + rng.normal(0, noise_px * px, n)) * ppc) / ppc, 0.0)
    cols = np.sqrt(np.maximum(s["X"], 0.0) * ppc) + 1.0
    area = np.where(grown, s["area"], 0.0) + _ar1(rng, n, 3.0 * noise_px, 0.5) * cols * px * px
    th_sd = np.degrees(noise_px * px * math.sqrt(12) / np.maximum(0.6 * s["X"], 0.3)) / np.sqrt(
        np.maximum(0.6 * s["X"] * ppc, 1.0))
    theta = s["theta"] + rng.normal(0, 1.0, n) * th_sd
    return {"t_video_s": s["t_video_s"], "area": area, "X": X, "theta": theta, "apex": apex,
            "h": s["container_cm"] - apex, "container_cm": s["container_cm"]}


def noisy_run(*, F=2.68, h=1.5, ppc=20.0, fps=30.0, noise_px=0.5, seed=0, mode="fixed", h0=23.5) -> NoisyRun:
    w, hh = frame_size(ppc)
    doc = simulate(F_cm2_s=F, h_cm=h, h0_cm=h0, mode=mode, fps=fps, width_px=w, height_px=hh, seed=seed)
    rng = np.random.default_rng(1000 + seed)
    ppc_used = float(doc["camera"]["px_per_cm"])
    s = noisy_series(doc["series"], ppc_used, rng, noise_px)
    tr = analyze_transition(s["t_video_s"], s["area"], s["X"], s["theta"],
                            length_cm=float(doc["params"]["length_cm"])).to_dict()
    meta = {"feed": {"mode": mode, "h_cm": h} if mode == "fixed" else {"mode": mode, "h0_cm": h0},
            "cell": {"width_mm": float(doc["params"]["width_mm"]), "length_cm": float(doc["params"]["length_cm"])},
            "camera": dict(doc["camera"])}
    return NoisyRun(doc["summary"], s, tr, meta, ppc_used, fps)


def scenario(i: int) -> dict:
    """The i-th seeded scene of the coverage set: varied F_in, h, noise,
    px_per_cm (12..40) and fps (30..60); transitions inside the cell."""
    rng = np.random.default_rng(7919 * (i + 1))
    while True:
        F = float(rng.uniform(0.75, 4.0))
        h = float(rng.uniform(1.0, 8.0))
        if 2.5 <= 3.27 * F * math.sqrt(h) <= 20.0:
            break
    return {"F": round(F, 3), "h": round(h, 2), "ppc": float(rng.uniform(12, 40)),
            "fps": float(rng.choice([30.0, 50.0, 60.0])), "noise_px": float(rng.uniform(0.3, 1.0)), "seed": i}
