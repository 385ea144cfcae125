"""Camera effects the scene generator does not model, applied to its frames.

Real cameras flicker under mains light, defocus, crush or lift the darks
(gamma), adjust their exposure as the heap grows, interlace, have hot pixels,
vignette, roll a band of light down the frame and shake; a lamp is switched on. Each check here renders a
seeded synthetic scene losslessly (FFV1), applies one such effect to every
frame, re-encodes it (MJPEG, or H.264), ingests it with the scene's own
metadata and rig log (the effects keep the geometry) and compares the result
with the truth. docs/stress.md quotes the table this prints:

    heaparchive study camera-effects OUTDIR [--spec quick] [--codec h264] [--effects blur,gamma-2]
"""

from __future__ import annotations

import math
import shutil
from pathlib import Path
from typing import Callable

import numpy as np

from ..errors import InputError
from .runner import LogFn, checked_row, format_spot_table, log_stderr, run_case, write_outputs

__all__ = ["EFFECTS", "BASES", "CODECS", "apply_effect", "camera_effect_checks", "run_camera_effects"]

#: name -> f(frame float32, index, n_frames, fps, rng, state dict) -> frame (float, clipped after)
Effect = Callable[[np.ndarray, int, int, float, np.random.Generator, dict], np.ndarray]


def _flicker(img, i, n, fps, rng, st):
    """Mains flicker aliased to 10 Hz, 8 %, plus 2 % frame-to-frame gain noise."""
    return img * (1.0 + 0.08 * math.sin(2 * math.pi * 10.0 * i / fps) + 0.02 * rng.standard_normal())


def _blur(img, i, n, fps, rng, st):
    """Defocus: a Gaussian blur of 2 px."""
    import cv2

    return cv2.GaussianBlur(img, (0, 0), 2.0)


def _gamma(g: float) -> Effect:
    def f(img, i, n, fps, rng, st):
        return 255.0 * (np.clip(img, 0, 255) / 255.0) ** g
    f.__doc__ = f"A response curve of gamma {g} (>1 crushes the darks, <1 lifts them)."
    return f


def _low_contrast(img, i, n, fps, rng, st):
    """The grey levels squeezed to 35 % around mid-grey."""
    return 128.0 + 0.35 * (img - 128.0)


def _auto_exposure(img, i, n, fps, rng, st):
    """The exposure falls by 30 % over the run."""
    return img * (1.0 - 0.3 * i / max(1, n))


def _interlace(img, i, n, fps, rng, st):
    """Odd rows from the previous frame (an interlaced camera)."""
    prev = st.get("prev", img)
    st["prev"] = img.copy()
    out = img.copy()
    out[1::2] = prev[1::2]
    return out


def _hot_pixels(img, i, n, fps, rng, st):
    """0.2 % stuck-white pixels and 0.1 % random ones each frame."""
    if "hot" not in st:
        st["hot"] = rng.random(img.shape) < 0.002
    out = img.copy()
    out[st["hot"]] = 255.0
    s = rng.random(img.shape) < 0.001
    out[s] = rng.integers(0, 256, int(s.sum()))
    return out


def _vignette(img, i, n, fps, rng, st):
    """A radial fall-off to 70 % in the corners."""
    if "v" not in st:
        h, w = img.shape
        y, x = np.mgrid[0:h, 0:w]
        st["v"] = (1.0 - 0.3 * (((x - w / 2) / (w / 2)) ** 2 + ((y - h / 2) / (h / 2)) ** 2)).astype(np.float32)
    return img * st["v"]


def _rolling_band(img, i, n, fps, rng, st):
    """A 10 % band of light rolling down the frame (rolling shutter under flicker)."""
    y = np.arange(img.shape[0], dtype=np.float32)[:, None]
    return img * (1.0 + 0.1 * np.sin(2 * math.pi * (y / img.shape[0] * 1.5 - i * 0.37)))


def _shake(img, i, n, fps, rng, st):
    """Camera vibration: each frame shifted by a random sub-pixel offset (0.5 px rms each way)."""
    import cv2

    dx, dy = rng.normal(0.0, 0.5, 2)
    m = np.float32([[1, 0, dx], [0, 1, dy]])
    return cv2.warpAffine(img, m, (img.shape[1], img.shape[0]), flags=cv2.INTER_LINEAR,
                          borderMode=cv2.BORDER_REPLICATE)


def _light_step(img, i, n, fps, rng, st):
    """A lamp switched on half way through: +15 % brightness from then on."""
    return img * (1.15 if i >= n // 2 else 1.0)


def _combo(img, i, n, fps, rng, st):
    """Defocus, then gamma 2, then flicker."""
    return _flicker(_gamma(2.0)(_blur(img, i, n, fps, rng, st), i, n, fps, rng, st), i, n, fps, rng, st)


EFFECTS: dict[str, Effect] = {
    "none": lambda img, i, n, fps, rng, st: img,
    "flicker": _flicker, "blur": _blur, "gamma-0.5": _gamma(0.5), "gamma-2": _gamma(2.0), "gamma-3": _gamma(3.0),
    "low-contrast": _low_contrast, "auto-exposure": _auto_exposure, "interlace": _interlace,
    "hot-pixels": _hot_pixels, "vignette": _vignette, "rolling-band": _rolling_band, "shake": _shake,
    "light-step": _light_step, "combo": _combo,
}

#: the scenes every effect is applied to (synth parameters)
BASES: dict[str, dict] = {
    "front-lit": {"F_cm2_s": 2.68, "h_cm": 1.5, "seed": 71},
    "back-lit": {"F_cm2_s": 2.0, "h_cm": 3.0, "polarity": "dark", "seed": 72},
}

#: the codecs the re-encoded video may use (the synth's writers, at their default extension)
CODECS = ("mjpeg", "mpeg4", "h264")


def _ext(codec: str) -> str:
    from heaparchive.synth.scene import CODEC_EXTENSIONS

    return CODEC_EXTENSIONS[codec][0]


def apply_effect(video: Path, out: Path, effect: str, codec: str = "mjpeg", seed: int = 0) -> Path:
    """`video` with `effect` applied to every frame, encoded with `codec` at `out`."""
    from heaparchive.inputs.video import probe, read_frames
    from heaparchive.synth.writers import open_sink

    f = EFFECTS[effect]
    info = probe(video)
    rng = np.random.default_rng(seed)
    state: dict = {}
    sink = open_sink(out, codec, _ext(codec), info.fps, info.width, info.height, qscale=4)
    try:
        for i, img in read_frames(video, info):
            res = f(img.astype(np.float32), i, info.n_frames, info.fps, rng, state)
            sink.write(np.clip(res, 0, 255).astype(np.uint8))
    except BaseException:
        sink.abort()
        raise
    sink.close()
    return out


def _check_effects(effects: list[str]) -> None:
    unknown = [e for e in effects if e not in EFFECTS]
    if unknown:
        raise InputError(f"unknown camera effect(s) {', '.join(map(repr, unknown))} (known: {', '.join(EFFECTS)})")


def camera_effect_checks(workdir: str | Path, *, effects: list[str] | None = None, codec: str = "mjpeg",
                         spec: str = "standard", bases: list[str] | None = None,
                         log: LogFn | None = None) -> list[dict]:
    """One row per (effect, base scene): the signed errors of `runner.scene_errors`
    and the h error, as `spotcheck.spot_checks` gives them (scenes made and
    removed under `workdir`). Unknown effects are refused before any scene is made."""
    def run(d: Path, effect: str, params: dict) -> tuple[dict, dict]:
        def effected(video: Path, wd: Path) -> Path:
            return apply_effect(video, wd / f"run.{_ext(codec)}", effect, codec, seed=params["seed"])

        return run_case({**params, "codec": "ffv1"}, d, spec=spec, transform=effected)

    effects = list(effects or EFFECTS)
    _check_effects(effects)
    rows = []
    for effect in effects:
        for base in bases or list(BASES):
            params = BASES[base]
            d = Path(workdir) / f"{effect}-{base}"
            shutil.rmtree(d, ignore_errors=True)
            row = {"scene": f"{effect} ({base}, {codec})", "effect": effect, "base": base, "codec": codec}
            rows.append(checked_row(row, d, lambda d, e=effect, p=params: run(d, e, p), log))
    return rows


def run_camera_effects(outdir: str | Path, *, effects: list[str] | None = None, codec: str = "mjpeg",
                       spec: str = "standard", log: LogFn | None = log_stderr) -> tuple[list[dict], str]:
    """Every (effect, base scene) check into `outdir` (``camera_effects.json``
    and ``camera_effects.md``; the scenes are made and removed under
    ``work/``): the rows and the table. Unknown effects are refused
    (`InputError`) before anything is written."""
    if effects:
        _check_effects(effects)
    out = Path(outdir)
    out.mkdir(parents=True, exist_ok=True)
    rows = camera_effect_checks(out / "work", effects=effects, codec=codec, spec=spec, log=log)
    table = format_spot_table(rows)
    write_outputs(out, "camera_effects", {"spec": spec, "codec": codec, "rows": rows}, table, table_ext="md")
    return rows, table
