"""Digest of every product the pipeline makes on the bench suite and the accuracy matrix.

Used to prove that a refactor changes no behaviour: run it before and after,
then compare the two files (``--compare OLD.json``). Each (scene, setting) row
holds the sha256 of the input video, the sha256 of every measure, series and
event array (dtype, shape and bytes), the run's summary as the archive stores it,
and the sha256 of the products' zarr metadata (every group's attributes but the
provenance, which names snapshots; every array's zarr.json as a parsed document).

    python scripts/products_digest.py OUT.json [--scenes-dir DIR] [--only NAME ...]
    python scripts/products_digest.py NEW.json --compare OLD.json   # exit 1 on any difference

The scene parameters are written here (not imported from the tests or the bench)
so that the list stays the same whatever the refactor moves.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import shutil
import sys
import tempfile
from pathlib import Path

import numpy as np

from heaparchive.archive import layout
from heaparchive.archive.repo import Archive
from heaparchive.operations.ingest import ingest
from heaparchive.pipeline.process import process
from heaparchive.pipeline.spec import load_spec, parse_spec
from heaparchive.synth import generate

_LONG = dict(mode="fixed", F_cm2_s=0.6, h_cm=16.0, codec="mpeg4", polarity="bright", seed=107)

#: the accuracy matrix (tests/pipeline/test_accuracy.py) and the bench suite (bench/suite.py FULL_SCENES)
SCENES: dict[str, dict] = {
    "acc-fixed-F2.68-h1.5-mjpeg-bright": dict(mode="fixed", F_cm2_s=2.68, h_cm=1.5, codec="mjpeg", polarity="bright", seed=11),
    "acc-fixed-F1.2-h4-mpeg4-dark": dict(mode="fixed", F_cm2_s=1.2, h_cm=4.0, codec="mpeg4", polarity="dark", seed=12),
    "acc-fixed-F2.0-h2.5-ffv1-bright": dict(mode="fixed", F_cm2_s=2.0, h_cm=2.5, codec="ffv1", polarity="bright", seed=13),
    "acc-variable-F2.0-h0_12-mjpeg-dark": dict(mode="variable", F_cm2_s=2.0, h0_cm=12.0, codec="mjpeg", polarity="dark", seed=14),
    "acc-variable-F1.5-h0_18-mpeg4-bright": dict(mode="variable", F_cm2_s=1.5, h0_cm=18.0, codec="mpeg4", polarity="bright", seed=15),
    "acc-fixed-F2.68-h1.5-right-wall": dict(mode="fixed", F_cm2_s=2.68, h_cm=1.5, codec="mjpeg", closed_wall="right", seed=16),
    "acc-fixed-F2.68-h1.5-1024-mpeg4-dark": dict(mode="fixed", F_cm2_s=2.68, h_cm=1.5, codec="mpeg4", polarity="dark",
                                                 width_px=1024, height_px=768, seed=21),
    "acc-variable-F2.43-h0_23.5-1024-ffv1": dict(mode="variable", F_cm2_s=2.43, h0_cm=23.5, codec="ffv1",
                                                 width_px=1024, height_px=768, seed=22),
    "acc-fixed-F0.75-h8-1024-mjpeg-dark": dict(mode="fixed", F_cm2_s=0.75, h_cm=8.0, codec="mjpeg", polarity="dark",
                                               width_px=1024, height_px=768, seed=23),
    "bench-fixed-640-mpeg4-dark-t0": dict(mode="fixed", F_cm2_s=1.2, h_cm=4.0, codec="mpeg4", polarity="dark",
                                          t0_video_s=4.0, seed=102),
    "bench-variable-1024-mpeg4-dark": dict(mode="variable", F_cm2_s=2.43, h0_cm=23.5, codec="mpeg4", polarity="dark",
                                           width_px=1024, height_px=768, seed=104),
    "bench-continuous-open-end-640-mjpeg-dark": dict(mode="fixed", F_cm2_s=6.0, h_cm=6.0, codec="mjpeg", polarity="dark",
                                                     duration_s=50.0, stop_at_open_end=False, seed=106),
    "bench-long-9000-640-mpeg4-bright": dict(_LONG, duration_s=300.0),
}

#: (name, base spec, changes, workers); every scene runs `standard`, the BROAD scenes run them all
SETTINGS = (
    ("standard", "standard", {}, 1),
    ("standard-2w", "standard", {}, 2),
    ("quick", "quick", {}, 1),
    ("coarse8", "standard", {"decode.coarse_stride": 8}, 1),
    ("no-skips", "standard", {"decode.roi_only": False, "decode.skip_before_t0": False,
                              "decode.stop_at_open_end": False}, 1),
    ("no-spacetime", "standard", {"products.surface": False, "products.wall_line": False}, 1),
)
BROAD = ("acc-fixed-F2.68-h1.5-mjpeg-bright", "acc-fixed-F2.0-h2.5-ffv1-bright", "bench-fixed-640-mpeg4-dark-t0",
         "bench-continuous-open-end-640-mjpeg-dark", "bench-long-9000-640-mpeg4-bright")


def _spec(base: str, changes: dict, name: str):
    d = json.loads(json.dumps(load_spec(base).to_dict()))
    d["name"] = name
    for dotted, value in changes.items():
        section, _, key = dotted.partition(".")
        d.setdefault(section, {})[key] = value
    return parse_spec(d, source=f"digest:{name}")


def _sha_file(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _sha_array(a) -> str:
    a = np.ascontiguousarray(np.asarray(a))
    h = hashlib.sha256(f"{a.dtype.str}{a.shape}".encode())
    h.update(a.tobytes())
    return h.hexdigest()[:24]


def _metadata(p) -> str:
    docs = {"": sorted(k for k in p.attrs if k != "provenance")}
    for path, node in sorted(p.members(max_depth=None)):
        docs[path] = node.metadata.to_dict()
    return hashlib.sha256(json.dumps(docs, sort_keys=True, default=str).encode()).hexdigest()[:24]


def _products(arch_dir: Path, run_id: str) -> dict:
    root = Archive.open(arch_dir).read().root
    g = layout.run_group(root, run_id)
    p = g["products"]
    out = {"summary": json.loads(json.dumps(dict(p.attrs).get("summary"), default=str)), "zarr_metadata": _metadata(p)}
    for sub in ("measure", "series", "events"):
        if sub in p:
            out[sub] = {k: _sha_array(p[sub][k][:]) for k in sorted(p[sub].array_keys())}
    return out


def scene_files(name: str, scenes_dir: Path):
    folder = scenes_dir / name
    done = folder / "done.json"
    if not done.is_file():
        tmp = scenes_dir / (name + ".tmp")
        shutil.rmtree(tmp, ignore_errors=True)
        res = generate(tmp, stem="run", **SCENES[name])
        done_tmp = tmp / "done.json"
        done_tmp.write_text(json.dumps({"video": res.video.name, "meta": res.meta.name,
                                        "rig_log": res.rig_log.name}))
        shutil.rmtree(folder, ignore_errors=True)
        tmp.rename(folder)
    d = json.loads(done.read_text())
    return folder / d["video"], folder / d["meta"], folder / d["rig_log"]


def digest(scenes_dir: Path, only: list[str] | None) -> dict:
    rows = {}
    for name in SCENES:
        if only and name not in only:
            continue
        video, meta, rig = scene_files(name, scenes_dir)
        for sname, base, changes, workers in SETTINGS:
            if sname != "standard" and name not in BROAD:
                continue
            with tempfile.TemporaryDirectory() as tmp:
                arch = Path(tmp) / "arch"
                ing = ingest(arch, video, meta, rig)
                [rep] = process(arch, [ing.run_id], _spec(base, changes, sname), workers=workers, keep_going=False)
                row = {"video_sha256": _sha_file(video), "status": rep.status, **_products(arch, ing.run_id)}
            rows[f"{name}/{sname}"] = row
            print(f"{name}/{sname}: X_c={row['summary'].get('X_c_cm')} t_c={row['summary'].get('t_c_s')}",
                  file=sys.stderr, flush=True)
    return rows


def compare(new: dict, old: dict) -> list[str]:
    diffs = []
    for key in sorted(set(new) | set(old)):
        if key not in new or key not in old:
            diffs.append(f"{key}: only in {'new' if key in new else 'old'}")
            continue
        a, b = new[key], old[key]
        for part in sorted(set(a) | set(b)):
            if a.get(part) != b.get(part):
                diffs.append(f"{key}: {part} differs")
    return diffs


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out", type=Path)
    ap.add_argument("--scenes-dir", type=Path, default=Path(tempfile.gettempdir()) / "heaparchive-digest-scenes")
    ap.add_argument("--only", nargs="*")
    ap.add_argument("--compare", type=Path, help="an earlier digest: list every difference, exit 1 if any")
    a = ap.parse_args(argv)
    if a.compare and a.out.is_file():
        new = json.loads(a.out.read_text())
    else:
        a.scenes_dir.mkdir(parents=True, exist_ok=True)
        new = digest(a.scenes_dir, a.only)
        a.out.write_text(json.dumps(new, indent=1, sort_keys=True))
    if a.compare:
        diffs = compare(new, json.loads(a.compare.read_text()))
        print("\n".join(diffs) if diffs else f"identical: {len(new)} (scene, setting) rows")
        return 1 if diffs else 0
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
