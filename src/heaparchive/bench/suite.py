"""The benchmark suite: which synthetic scenes, which pipeline settings.

A `Scene` is a name plus SceneParams fields; it is generated once into a cache
folder keyed by a hash of its full (normalised) parameters, and reused while
the parameters stay the same. A `Setting` is a pipeline spec built from a
shipped spec's dict with one change (`parse_spec`, so it is validated exactly
like a user's TOML), plus the number of workers.
"""

from __future__ import annotations

import hashlib
import json
import re
import shutil
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

from ..errors import InputError

__all__ = ["Scene", "Setting", "CachedScene", "FULL_SCENES", "LONG_SCENES", "LAB_BATCH", "TINY_SCENES", "SETTINGS", "TINY_SETTINGS",
           "scaling_scenes", "select", "build_spec", "spec_dict", "scene_key", "ensure_scene"]

#: Bump when the generator changes in a way that makes cached scenes stale
#: although their parameters are the same.
CACHE_VERSION = 1


@dataclass(frozen=True)
class Scene:
    name: str
    params: dict[str, Any]
    note: str = ""


@dataclass(frozen=True)
class Setting:
    """`base` is a shipped pipeline ("standard", "quick"); `changes` maps
    "section.key" to a value; `workers` is passed to compute_run."""

    name: str
    base: str = "standard"
    changes: dict[str, Any] = field(default_factory=dict)
    workers: int = 1
    note: str = ""


# --------------------------------------------------------------------- scenes
_LONG = dict(mode="fixed", F_cm2_s=0.6, h_cm=16.0, codec="mpeg4", polarity="bright", seed=107)

FULL_SCENES: tuple[Scene, ...] = (
    Scene("fixed-640-mjpeg-bright", dict(mode="fixed", F_cm2_s=2.68, h_cm=1.5, codec="mjpeg", polarity="bright",
                                         seed=101), "the paper's example run"),
    Scene("fixed-640-mpeg4-dark-t0", dict(mode="fixed", F_cm2_s=1.2, h_cm=4.0, codec="mpeg4", polarity="dark",
                                          t0_video_s=4.0, seed=102), "4 s of empty cell before the first grains"),
    Scene("variable-640-ffv1-bright", dict(mode="variable", F_cm2_s=2.0, h0_cm=12.0, codec="ffv1",
                                           polarity="bright", seed=103)),
    Scene("variable-1024-mpeg4-dark", dict(mode="variable", F_cm2_s=2.43, h0_cm=23.5, codec="mpeg4", polarity="dark",
                                           width_px=1024, height_px=768, seed=104)),
    Scene("fixed-1024-mjpeg-bright", dict(mode="fixed", F_cm2_s=2.68, h_cm=1.5, codec="mjpeg", polarity="bright",
                                          width_px=1024, height_px=768, seed=105)),
    Scene("continuous-open-end-640-mjpeg-dark",
          dict(mode="fixed", F_cm2_s=6.0, h_cm=6.0, codec="mjpeg", polarity="dark", duration_s=50.0,
               stop_at_open_end=False, seed=106),
          "X_c = P F sqrt(h) = 48 cm > 28 cm: continuous to the open end (~42 s), filmed 8 s beyond it"),
    Scene("long-9000-640-mpeg4-bright", dict(_LONG, duration_s=300.0),
          "300 s at 30 fps, low flux: transition at ~35 s, then intermittent"),
)

#: runs as a lab records them (issue 27): 3030 frames (101 s at 30 fps) at 1024x768 and 1920x1080, and the
#: 1024x768 one filmed by a camera rolled 1.2 deg; not in FULL_SCENES (generating them takes minutes):
#: `heaparchive bench --scenes long-3030-1024-mpeg4,...` runs them.
LONG_SCENES: tuple[Scene, ...] = (
    Scene("long-3030-1024-mpeg4", dict(_LONG, width_px=1024, height_px=768, duration_s=101.0, seed=108),
          "101 s at 30 fps, 1024x768, level camera"),
    Scene("long-3030-1024-mpeg4-rolled", dict(_LONG, width_px=1024, height_px=768, duration_s=101.0, roll_deg=1.2,
                                              seed=108), "the same run filmed by a camera rolled 1.2 deg"),
    Scene("long-3030-1920-mpeg4", dict(_LONG, width_px=1920, height_px=1080, duration_s=101.0, seed=109),
          "101 s at 30 fps, 1920x1080"),
)

#: the batch of issue 27: 9 runs of about 1000 frames at 512x384 (`bench --batch-scenes lab`)
LAB_BATCH: tuple[Scene, ...] = tuple(
    Scene(f"batch-512-{i}", dict(mode="fixed", F_cm2_s=F, h_cm=h, codec="mpeg4", polarity="bright",
                                 width_px=512, height_px=384, duration_s=33.4, seed=120 + i))
    for i, (F, h) in enumerate([(1.2, 4.0), (2.0, 2.5), (2.68, 1.5), (1.5, 3.0), (1.0, 6.0), (2.2, 2.0),
                                (1.8, 3.5), (1.4, 5.0), (2.5, 1.0)]))

TINY_SCENES: tuple[Scene, ...] = (
    Scene("tiny-fixed-320-mjpeg", dict(mode="fixed", F_cm2_s=3.0, h_cm=0.5, codec="mjpeg", width_px=320,
                                       height_px=240, duration_s=12.0, seed=1), "transition at ~5 s"),
    Scene("tiny-continuous-320-mjpeg-dark",
          dict(mode="fixed", F_cm2_s=6.0, h_cm=4.0, length_cm=10.0, codec="mjpeg", polarity="dark",
               width_px=320, height_px=240, duration_s=8.0, stop_at_open_end=False, seed=2),
          "10 cm cell reached at ~5 s without a transition"),
)


def scaling_scenes(quick: bool = False) -> tuple[Scene, ...]:
    """Same scene at several lengths and two resolutions (the 640x480, 9000-frame
    one is the suite's long scene, so it is generated once)."""
    if quick:
        base = dict(TINY_SCENES[0].params)
        grid = [(n, w, h) for w, h in ((320, 240), (480, 360)) for n in (120, 360)]
    else:
        base = dict(_LONG)
        grid = [(n, w, h) for w, h in ((640, 480), (1024, 768)) for n in (1000, 3000, 9000)]
    fps = float(base.get("fps", 30.0))
    out = []
    for n, w, h in grid:
        p = dict(base, width_px=w, height_px=h, duration_s=n / fps)
        out.append(Scene(f"scale-{w}x{h}-{n}", p))
    return tuple(out)


# ------------------------------------------------------------------- settings
_OFF_SKIPS = {"decode.roi_only": False, "decode.skip_before_t0": False, "decode.stop_at_open_end": False}

SETTINGS: tuple[Setting, ...] = (
    Setting("standard", note="shipped standard pipeline (skip strategies on, coarse-to-fine off)"),
    Setting("standard-2w", workers=2, note="standard with 2 workers"),
    Setting("quick", base="quick", note="shipped quick pipeline"),
    Setting("standard-no-roi", changes={"decode.roi_only": False}),
    Setting("standard-no-t0-skip", changes={"decode.skip_before_t0": False}),
    Setting("standard-no-open-end-stop", changes={"decode.stop_at_open_end": False}),
    Setting("standard+coarse8", changes={"decode.coarse_stride": 8}),
    Setting("standard-no-spacetime", changes={"products.surface": False, "products.wall_line": False}),
    Setting("standard-no-skips", changes=dict(_OFF_SKIPS), note="every skip strategy off"),
)

TINY_SETTINGS: tuple[str, ...] = ("standard", "quick")


def select(items, names: list[str] | None, what: str):
    """Keep `items` whose .name is in `names` (in the order given); None keeps all."""
    if not names:
        return tuple(items)
    by = {i.name: i for i in items}
    unknown = [n for n in names if n not in by]
    if unknown:
        raise InputError(f"bench: unknown {what} {', '.join(map(repr, unknown))}; known: {', '.join(by)}")
    return tuple(by[n] for n in names)


def spec_dict(setting: Setting) -> dict:
    """The shipped spec's dict with the setting's changes applied (not yet validated)."""
    from ..pipeline.spec import load_spec

    d = json.loads(json.dumps(load_spec(setting.base).to_dict()))
    d["name"] = re.sub(r"[^A-Za-z0-9._-]", "_", setting.name)[:64]
    for dotted, value in setting.changes.items():
        section, _, key = dotted.partition(".")
        if not key:
            raise InputError(f"bench setting {setting.name}: change {dotted!r} is not 'section.key'")
        d.setdefault(section, {})[key] = value
    return d


def build_spec(setting: Setting):
    """A validated PipelineSpec for the setting."""
    from ..pipeline.spec import parse_spec

    return parse_spec(spec_dict(setting), source=f"bench:{setting.name}")


# ---------------------------------------------------------------------- cache
@dataclass(frozen=True)
class CachedScene:
    scene: Scene
    folder: Path
    video: Path
    meta: Path
    rig_log: Path
    truth_path: Path
    n_frames: int
    width: int
    height: int
    truth: dict  # the truth summary
    generated: bool  # False when reused from the cache


def scene_key(scene: Scene) -> str:
    """Hash of the scene's full, normalised parameters (every default filled in)."""
    from ..synth import SceneParams

    params = SceneParams(**scene.params).to_dict()
    blob = json.dumps({"v": CACHE_VERSION, "params": params}, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


def _load_cached(scene: Scene, folder: Path, generated: bool) -> CachedScene:
    done = json.loads((folder / "done.json").read_text())
    truth = json.loads((folder / done["truth"]).read_text())["summary"]
    p = done["params"]
    return CachedScene(scene, folder, folder / done["video"], folder / done["meta"], folder / done["rig_log"],
                       folder / done["truth"], int(done["n_frames"]), int(p["width_px"]), int(p["height_px"]),
                       truth, generated)


def ensure_scene(scene: Scene, cache_dir: Path, log: Callable[[str], None] | None = None) -> CachedScene:
    """Generate the scene into `cache_dir/<name>-<key>/`, or reuse a folder of
    the same key (same parameters, whatever its scene name)."""
    from ..synth import SceneParams, generate

    key = scene_key(scene)
    folder = Path(cache_dir) / f"{scene.name}-{key}"
    if (folder / "done.json").is_file():
        return _load_cached(scene, folder, False)
    if Path(cache_dir).is_dir():  # the same parameters under another scene name: reuse those files
        for other in sorted(Path(cache_dir).glob(f"*-{key}")):
            if (other / "done.json").is_file():
                return _load_cached(scene, other, False)
    folder.parent.mkdir(parents=True, exist_ok=True)
    tmp = folder.with_name(folder.name + ".tmp")
    shutil.rmtree(tmp, ignore_errors=True)
    if log:
        log(f"generating scene {scene.name} ...")
    params = SceneParams(**scene.params)
    res = generate(tmp, params, stem="run")
    done = {"scene": scene.name, "key": key, "params": params.to_dict(), "video": res.video.name,
            "meta": res.meta.name, "rig_log": res.rig_log.name, "truth": res.truth.name, "n_frames": res.n_frames}
    (tmp / "done.json").write_text(json.dumps(done, indent=2))
    shutil.rmtree(folder, ignore_errors=True)
    tmp.rename(folder)
    return _load_cached(scene, folder, True)

