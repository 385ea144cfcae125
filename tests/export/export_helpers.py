"""Fake products for export tests: what the pipeline will write, with NaNs where values are missing."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from heaparchive.archive import layout
from heaparchive.archive.repo import Archive


def _products(n_frames: int, n_series: int, *, spacetime: bool, seed: int):
    rng = np.random.default_rng(seed)
    t_video = np.arange(n_frames) / 30.0
    nx, ny = 32, 12
    x = (np.arange(nx) + 0.5) * 0.1
    y = (np.arange(ny) + 0.5) * 0.1
    X = np.linspace(0.5, 3.0, n_frames)
    # the archive stores the floor (0.0) beyond the toe, as the pipeline does; the export makes it NaN
    surface = np.where(x[None, :] < X[:, None], (X[:, None] - x[None, :]) * 0.6, 0.0).astype(np.float32)
    surface[:2] = 0.0          # frames before the heap: no X, no surface
    X[:2] = np.nan
    wall = rng.integers(0, 256, size=(n_frames, ny), dtype=np.uint8)
    measure = {
        "t_video_s": (("frame",), t_video, "s", "frame time on the video clock"),
        "area": (("frame",), X ** 2 * 0.3, "cm2", "side-view area of the heap"),
        "X": (("frame",), X, "cm", "base length"),
        "theta": (("frame",), np.full(n_frames, 31.0), "degree", "mean slope"),
        "apex": (("frame",), X * 0.6, "cm", "apex height"),
        "x": (("x",), x, "cm", "distance from the closed wall"),
        "y": (("y",), y, "cm", "height above the floor"),
    }
    if spacetime:
        measure["surface"] = (("frame", "x"), surface, "cm", "free-surface height above the floor")
        measure["wall_line"] = (("frame", "y"), wall, "1", "image intensity along the closed wall")
    t = np.arange(n_series) / 30.0
    area = 0.3 * (0.5 + t) ** 2 + rng.normal(0, 1e-3, n_series)
    theta = 30.0 + rng.normal(0, 0.5, n_series)
    theta[:3] = np.nan
    h = 1.5 + rng.normal(0, 0.01, n_series)
    h[-2:] = np.nan
    series = {
        "t": (("t",), t, "s", "time since the first grains touched the cell floor"),
        "area": (("t",), area, "cm2", "side-view area of the heap"),
        "X": (("t",), 0.5 + t, "cm", "base length from the closed wall to the toe"),
        "theta": (("t",), theta, "degree", "mean slope of the free surface"),
        "apex": (("t",), 0.3 + 0.6 * t, "cm", "heap height at the closed wall"),
        "h": (("t",), h, "cm", "deposition height: container outlet height minus apex height"),
    }
    return measure, series


#: tiny-run's material: non-ASCII text, which NetCDF files hold transliterated (plus the UTF-8 original)
MATERIAL = "arena de Cañón (Martínez)"

PROV = {"pipeline": "standard", "pipeline_sha256": "ab" * 32, "code_version": "0.1.0",
        "input_sha256": None, "input_snapshot": None,
        "steps": {"measure": {"key": "k1", "code_version": "1"}, "analysis": {"key": "k2", "code_version": "1"}}}


def process_fake(arch: Archive, run_id: str, *, spacetime: bool, summary: dict, seed: int = 0) -> None:
    n_frames = arch.read().root[f"runs/{run_id}"].attrs["video"]["n_frames"]
    measure, series = _products(n_frames, n_frames - 4, spacetime=spacetime, seed=seed)
    snap = arch.head()
    with arch.transaction(f"process {run_id}", command="test") as root:
        g = layout.run_group(root, run_id)
        prov = {**PROV, "input_sha256": g.attrs["ingest"]["video_sha256"], "input_snapshot": snap}
        layout.write_products(g, measure=measure if spacetime else None, series=series,
                              summary={"run_id": run_id, **summary}, provenance=prov, coords={})


SUMMARY_A = {"mode": "fixed", "F_in_cm2_s": 2.68, "h_cm": 1.5, "h0_cm": None, "X_c_cm": 10.3, "X_c_min_cm": None,
             "t_c_s": 13.4, "theta_s_deg": 33.4, "regime": "intermittent", "n_avalanches": 12, "t0_video_s": 0.1333,
             "t_open_s": None, "X_c_cm_stderr": 0.04, "t_c_s_stderr": 0.11, "theta_s_deg_stderr": 0.2,
             "F_in_cm2_s_stderr": 0.013, "h_cm_stderr": 0.02,
             "quality": {"status": "suspect", "flags": [
                 {"name": "h_vs_feed", "value": 0.45, "threshold": 0.2, "message": "h differs from feed.h_cm"},
                 {"name": "early_transition", "value": 1.0, "threshold": 2.0, "message": "too early"}]}}
SUMMARY_B = {"mode": "variable", "F_in_cm2_s": 0.75, "h_cm": None, "h0_cm": 23.5, "X_c_cm": None, "X_c_min_cm": 5.25,
             "t_c_s": None, "theta_s_deg": None, "regime": "continuous", "n_avalanches": None, "t0_video_s": 0.0,
             "t_open_s": 0.5, "X_c_cm_stderr": 0.3, "F_in_cm2_s_stderr": 0.01}  # processed before the checks
#: the export's stderr of a value: missing where the value is (SUMMARY_B's X_c_cm_stderr)
STDERR_KEYS = ("X_c_cm", "t_c_s", "theta_s_deg", "F_in_cm2_s", "h_cm")


def exported_stderr(summary: dict, key: str):
    return summary.get(f"{key}_stderr") if summary.get(key) is not None else None


def exported_surface(measure: dict) -> np.ndarray:
    """The archive's surface with NaN beyond the toe (xpos > X) and in frames without X."""
    out = measure["surface"].astype(np.float32).copy()
    for i, X in enumerate(measure["X"]):
        out[i, ~(measure["x"] <= X)] = np.nan
    return out


def read_series(archive_path: Path, run_id: str, group: str = "series", ref: str | None = None) -> dict:
    root = Archive.open(archive_path).read(ref).root
    g = root[f"runs/{run_id}/products/{group}"]
    return {k: np.asarray(g[k][...]) for k in g.array_keys()}
