"""Small synthetic runs for the archive, reprocess and concurrency tests (shared helpers).

Any test imports it as `heap_scenes` (tests/ is on sys.path: pytest puts the
folder of tests/conftest.py there). Scenes are small (320x240,
15 fps, MJPEG: about 450 frames, 2 MB, 0.5 s to make) unless asked otherwise.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np

from heaparchive.archive import layout
from heaparchive.archive.repo import Archive
from heaparchive.synth import generate

SMALL = dict(width_px=320, height_px=240, fps=15, codec="mjpeg")
CLI = [sys.executable, "-m", "heaparchive"]


def make_scene(folder: Path, seed: int, **overrides):
    """One synthetic run `s<seed>` in `folder` (video, .json, .rig.csv, .truth.json)."""
    params = {**SMALL, **overrides}
    return generate(folder, stem=f"s{seed}", seed=seed, **params)


class SceneCache:
    """Scenes made once per session and copied into each test's own folder."""

    def __init__(self, root: Path):
        self.root = root
        self._made: dict[tuple, object] = {}

    def get(self, seed: int, **overrides):
        key = (seed, tuple(sorted(overrides.items())))
        if key not in self._made:
            d = self.root / f"scene-{len(self._made)}"
            self._made[key] = make_scene(d, seed, **overrides)
        return self._made[key]

    def folder(self, dest: Path, seeds, **overrides) -> Path:
        """A folder of runs (for batch ingest) holding copies of the scenes `seeds`."""
        dest.mkdir(parents=True, exist_ok=True)
        for seed in seeds:
            res = self.get(seed, **overrides)
            for p in (res.video, res.meta, res.rig_log):
                shutil.copy2(p, dest / p.name)
        return dest


def cli(*args, check: bool = True, timeout: float = 120, env: dict | None = None) -> subprocess.CompletedProcess:
    """Run the heaparchive CLI in a subprocess."""
    r = subprocess.run([*CLI, *map(str, args)], capture_output=True, text=True, timeout=timeout,
                       env={**os.environ, **(env or {})})
    if check and r.returncode != 0:
        raise AssertionError(f"heaparchive {' '.join(map(str, args))} exited {r.returncode}:\n{r.stdout}\n{r.stderr}")
    return r


def products(arch_path, run_id: str, ref: str | None = None) -> dict[str, np.ndarray]:
    """Every product array of a run, by 'stage/name'."""
    g = layout.run_group(Archive.open(arch_path).read(ref).root, run_id)
    if "products" not in g:
        return {}
    out = {}
    for stage in ("measure", "series"):
        if stage in g["products"]:
            grp = g["products"][stage]
            out.update({f"{stage}/{k}": np.asarray(grp[k][:]) for k in grp.array_keys()})
    return out


def raw_video(arch_path, run_id: str, ref: str | None = None) -> bytes:
    g = layout.run_group(Archive.open(arch_path).read(ref).root, run_id)
    return b"".join(layout.read_bytes(g["raw/video"]))


def check_run_complete(root, run_id: str, video_bytes: bytes | None = None) -> None:
    """A run visible in the archive has all its inputs (and, if any, complete products)."""
    import hashlib

    g = layout.run_group(root, run_id)
    ingest = dict(g.attrs["ingest"])
    data = b"".join(layout.read_bytes(g["raw/video"]))
    assert hashlib.sha256(data).hexdigest() == ingest["video_sha256"], run_id
    if video_bytes is not None:
        assert data == video_bytes
    n = int(g.attrs["video"]["n_frames"])
    assert g["video/t_video_s"].shape == (n,)
    assert layout.sha_index(root)[ingest["video_sha256"]] == run_id
    if "products" in g:
        p = g["products"]
        assert p.attrs["summary"]["run_id"] == run_id
        assert p.attrs["provenance"]["steps"]["measure"]["key"]
        assert "measure" in p and "series" in p
        m = p["measure"]
        k = m["t_video_s"].shape[0]
        assert all(m[a].shape[0] == k for a in ("area", "X", "theta", "apex"))
        s = p["series"]
        assert s["t"].shape == s["X"].shape


def compute_with_decoders(arch, run_id: str, spec, monkeypatch, n: int):
    """`compute_run` (forced) with the one-worker pipeline's split decoders set to `n`
    (`execution.INTRA_DECODERS`); returns its result and the decoder counts of the tasks that ran."""
    from heaparchive.pipeline import execution, schedule
    from heaparchive.pipeline import tasks as fr
    from heaparchive.pipeline.process import compute_run, plan_run

    seen: list[int] = []
    run_chunk = fr.run_chunk

    def spy(job, ahead=None, on_frames=None):
        seen.append(job.decoder.decoders)
        return run_chunk(job, ahead, on_frames)

    monkeypatch.setattr(schedule, "run_chunk", spy)
    monkeypatch.setattr(execution, "INTRA_DECODERS", n)
    out = compute_run(arch, run_id, spec, plan_run(arch.read().root, run_id, spec, force=True))
    return out, set(seen)
