"""Synthetic scenes with known answers: the project's test oracle and the
`heaparchive synth` command.

A scene is a seeded, physically sensible movie of a sand heap growing in a
Hele-Shaw cell, filmed from the side (continuous regime, transition at the
paper's X_c = P F sqrt(h), intermittent staircase, open end), written with
the metadata, rig log and ground truth an analysis should reproduce::

    from heaparchive.synth import generate
    res = generate("out/", F_cm2_s=2.68, h_cm=1.5, seed=0)
    res.video, res.meta, res.rig_log, res.truth   # paths
    res.summary["X_c_cm"]                          # the known answer

Modules: `scene` (parameters), `kinematics` (heap evolution), `rig`
(laser/motor loop), `truth` (frame clock, truth series, summary), `render`
(pixels), `camera` (roll, lens, a hand in front of the cell), `writers`
(files), `meta` (metadata JSON).
"""

from __future__ import annotations

import json
import math
import re
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from heaparchive.errors import InputError
from heaparchive.synth.camera import CameraEffects, truth_camera
from heaparchive.synth.kinematics import HeapKinematics, HeapState, transition_length
from heaparchive.synth.meta import metadata_dict
from heaparchive.synth.render import G_CM_S2, Layout, Renderer
from heaparchive.synth.scene import SceneParams
from heaparchive.synth.stems import check_stem, manifest_bytes, manifest_path
from heaparchive.synth.truth import (SceneModel, build_model, compute_series, events_info,
                                     model_info, rng_for, summarize)
from heaparchive.synth.writers import StagedFiles, csv_bytes, json_bytes, open_sink

__all__ = [
    "SceneParams",
    "SynthResult",
    "generate",
    "simulate",
    "iter_frames",
    "load_truth",
    "transition_length",
    "Layout",
]

_STEM = re.compile(r"^[A-Za-z0-9][A-Za-z0-9._-]{0,63}$")


@dataclass(frozen=True)
class SynthResult:
    """What `generate` wrote. `video` is a file, or a folder of PNGs for codec
    "png"; `summary` is the truth summary (also in the truth file)."""

    video: Path
    meta: Path
    rig_log: Path
    truth: Path
    run_id: str
    n_frames: int
    summary: dict[str, Any]


def _params(params: SceneParams | None, overrides: dict[str, Any]) -> SceneParams:
    if params is not None and not isinstance(params, SceneParams):
        raise InputError(f"generate: expected SceneParams or None for params. Got {params!r} instead.")
    p = params if params is not None else SceneParams()
    return p.replace(**overrides) if overrides else p


class _FramePainter:
    """Turns one frame's heap state into pixels (shared by generate and iter_frames)."""

    def __init__(self, model: SceneModel) -> None:
        p = model.params
        self.model = model
        self.layout = Layout.for_params(p)
        self.renderer = Renderer(p, self.layout, rng_for(p.seed, "static"), rng_for(p.seed, "dynamic"))
        self.x_cols = self.layout.column_x_cm()
        self.camera = CameraEffects(model, self.layout,
                                    rng_for(p.seed, "occluder") if p.occluder != "none" else None)

    def __call__(self, i: int, t: float, st: HeapState, scale: float, container: float) -> np.ndarray:
        H_cols = HeapKinematics.shape(st, self.x_cols)[0] * scale
        fd = HeapKinematics.flow_depth(st, self.x_cols)[0]
        stopped = bool(st.frozen[0])
        choked = stopped and self.model.kin.stop_reason == "choked"
        if choked:  # the heap buried the outlet: no more jet
            head: float | None = None
        elif t >= 0:
            head = 0.0
        else:  # the first grains are still falling from the outlet
            t_open_feed = -math.sqrt(2.0 * container / G_CM_S2)
            head = None if t < t_open_feed else container - 0.5 * G_CM_S2 * (t - t_open_feed) ** 2
        t_video = float(self.model.t_capture[i])
        img = self.renderer.frame(H_cols, flow_depth_cm=fd, container_cm=container,
                                  t_video=t_video, jet_head_cm=head, outflow=stopped and not choked)
        return self.camera(img, t_video)


def _truth_document(model: SceneModel, series: dict[str, np.ndarray], summary: dict) -> dict:
    rounded = {k: [None if not math.isfinite(v) else round(float(v), 6) for v in arr]
               for k, arr in series.items()}
    return {"summary": summary, "params": model.params.to_dict(), "model": model_info(model),
            "camera": truth_camera(model, Layout.for_params(model.params)),
            "events": events_info(model), "series": rounded}


def _truth_bytes(doc: dict) -> bytes:
    """Top-level keys on their own lines, summary/params pretty, series compact."""
    parts = []
    for k, v in doc.items():
        if k in ("summary", "params", "model", "camera"):
            body = json.dumps(v, indent=2, allow_nan=False).replace("\n", "\n  ")
        else:
            body = json_bytes(v, indent=None).decode().strip()
        parts.append(f"  {json.dumps(k)}: {body}")
    return ("{\n" + ",\n".join(parts) + "\n}\n").encode()


def simulate(params: SceneParams | None = None, **overrides: Any) -> dict[str, Any]:
    """The truth document of a scene without rendering or writing anything
    (same content as `<stem>.truth.json`; series as lists)."""
    p = _params(params, overrides)
    model = build_model(p)
    series = compute_series(model)
    return json.loads(_truth_bytes(_truth_document(model, series, summarize(model, series))))


def iter_frames(params: SceneParams | None = None, **overrides: Any
                ) -> Iterator[tuple[float, np.ndarray]]:
    """Yield (t_video_s, grey uint8 frame; RGB for a colour scene) of a scene, in memory (no codec);
    the frames are exactly those `generate` encodes."""
    p = _params(params, overrides)
    model = build_model(p)
    paint = _FramePainter(model)
    t_all = model.t_capture - p.t0_video_s
    cont = model.container(t_all)
    for i in range(model.n_frames):
        t = float(t_all[i])
        _, st, scale = model.kin.profile(t)
        yield float(model.t_video[i]), paint(i, t, st, scale, float(cont[i]))


def generate(outdir: str | Path, params: SceneParams | None = None, *, stem: str = "run",
             progress: Callable[[int, int], None] | None = None, force: bool = True,
             **overrides: Any) -> SynthResult:
    """Write one synthetic run into `outdir` (created if needed):

    * ``<stem>.<ext>`` video (or folder ``<stem>_frames/`` for codec "png"; a camera
      file ``<stem>.h5`` or ``<stem>.tif`` for codec "hdf5" or "tiff"),
    * ``<stem>.json`` run metadata (contract format, plus ``synthetic``),
    * ``<stem>.rig.csv`` rig log (``t_s,event,container_cm``),
    * ``<stem>.truth.json`` the known answer (summary, params, per-frame series).

    `overrides` are SceneParams fields applied on top of `params` (default
    SceneParams()). Files are written under temporary names and renamed into
    place at the end, with ``<stem>.manifest.json`` listing them; on error nothing is
    left behind. Files of the same stem that synth wrote before are replaced when `force`
    (the library's default; the CLI's --force), and refused otherwise; files it did not
    write are never replaced (`stems.check_stem`). `progress(done, total)` is called per frame.
    """
    p = _params(params, overrides)
    if not isinstance(stem, str) or not _STEM.match(stem):
        raise InputError(f"generate: expected a file stem matching {_STEM.pattern}. Got {stem!r} instead.")
    out = Path(outdir)
    if out.exists() and not out.is_dir():
        raise InputError(f"generate: output folder {str(out)!r} exists and is not a folder")
    out.mkdir(parents=True, exist_ok=True)

    model = build_model(p)
    paint = _FramePainter(model)
    video = out / (f"{stem}_frames" if p.codec == "png" else f"{stem}.{p.extension}")
    meta_path, rig_path, truth_path = (out / f"{stem}.json", out / f"{stem}.rig.csv",
                                       out / f"{stem}.truth.json")
    check_stem(out, stem, [video, meta_path, rig_path, truth_path], force=force)
    staged = StagedFiles(out)
    n = model.n_frames
    sink = open_sink(staged.temp_for(video), p.codec, p.extension, p.fps, p.width_px, p.height_px,
                     qscale=p.qscale, n_frames=n, bit_depth=p.bit_depth, rng=rng_for(p.seed, "depth"),
                     times_s=model.t_video if p.hdf5_times else None, colour=p.colour != "none")
    try:
        def on_frame(i, t, st, scale, c):
            sink.write(paint(i, t, st, scale, c))
            if progress is not None:
                progress(i + 1, n)

        series = compute_series(model, on_frame)
        sink.close()
        summary = summarize(model, series)
        staged.write_bytes(rig_path, csv_bytes(["t_s", "event", "container_cm"], model.rig_rows()))
        staged.write_bytes(meta_path, json_bytes(metadata_dict(p, paint.layout, truth_name=truth_path.name)))
        truth = _truth_bytes(_truth_document(model, series, summary))
        staged.write_bytes(manifest_path(out, stem), manifest_bytes(stem, staged.pending, {truth_path.name: len(truth)}))
        staged.write_bytes(truth_path, truth)  # last: renamed last, its presence means a complete scene
        staged.commit()
    except BaseException:
        sink.abort()
        staged.discard()
        raise
    return SynthResult(video=video, meta=meta_path, rig_log=rig_path, truth=truth_path,
                       run_id=p.derived_run_id, n_frames=n, summary=summary)


def load_truth(path: str | Path) -> dict[str, Any]:
    """Read a `<stem>.truth.json` (series as numpy arrays, None -> NaN)."""
    doc = json.loads(Path(path).read_text())
    doc["series"] = {k: np.array([np.nan if v is None else v for v in vals], dtype=float)
                     for k, vals in doc["series"].items()}
    return doc
