"""The catalog benchmark: archives of N runs, and how long the listing commands take on them.

    python scripts/bench_catalog.py OUT --runs 1000,10000

`make_archive` fills an archive with N runs quickly and honestly enough for
listing: every run is a real ingest (`ingest.run.plan_ingest` and `write_plan`,
so its group is what `heaparchive ingest` writes) of its own tiny frame folder
(two 64x48 PNG frames whose pixels carry the run's number, so no two videos
share a sha256), many runs per commit. Half of them get products: the arrays,
summary and calibration of one real processed synthetic run, its summary's
F_in, h, X_c and t_c varied per run (nine in ten marked as passing their
self-checks), with provenance keys made from the run's
own metadata and video (a tenth with an older analysis key, so that
`reprocess --dry-run` finds work). The catalog table is written by
`Archive.transaction` as in every commit. `time_commands` then runs each
command in fresh processes and keeps the median wall and CPU time.
"""

from __future__ import annotations

import json
import os
import resource
import statistics
import subprocess
import sys
import time
from pathlib import Path
from typing import Callable

import numpy as np

from ..archive import layout
from ..archive.repo import Archive

FLUXES = (0.75, 1.5, 2.68, 4.0)
HEIGHTS = (1.0, 1.5, 2.0, 3.0)
H0S = (10.0, 20.0, 30.0)
P_S_CM15 = 3.27


def template_run(workdir: Path, log: Callable[[str], None]) -> dict:
    """One real processed run (160x120 at 5 fps, standard): its metadata and products, read back."""
    from ..operations.ingest import ingest
    from ..pipeline.process import process
    from ..pipeline.spec import load_spec
    from ..synth import generate

    res = generate(workdir / "scene", stem="template", width_px=160, height_px=120, fps=5, codec="mjpeg", seed=0)
    arch_path = workdir / "template-archive"
    rid = ingest(arch_path, res.video, res.meta, res.rig_log).run_id
    log(f"catalog bench: processing the template run {rid}")
    [rep] = process(arch_path, [rid], load_spec("standard"))
    if rep.status != "processed":
        raise RuntimeError(f"catalog bench: the template run did not process: {rep.error}")
    g = layout.run_group(Archive.open(arch_path).read().root, rid)
    prods = g["products"]

    def arrays(grp) -> dict:
        return {k: (tuple(grp[k].metadata.dimension_names), np.asarray(grp[k][:]), grp[k].attrs.get("units"),
                    grp[k].attrs.get("long_name")) for k in grp.array_keys()}

    return {"meta": json.loads(Path(res.meta).read_text()), "summary": dict(prods.attrs["summary"]),
            "measure": arrays(prods["measure"]), "series": arrays(prods["series"]),
            "measure_attrs": dict(prods["measure"].attrs)}


def run_meta(template: dict, i: int) -> dict:
    """Run i's metadata: the template's, with its own id, date, feed and a camera that fits 64x48 frames."""
    meta = json.loads(json.dumps(template["meta"]))
    meta.pop("synthetic", None)
    meta["run_id"] = f"cat-{i:05d}"
    meta["date"] = f"2026-{1 + i % 12:02d}-{1 + i % 28:02d}"
    meta["camera"] = {**meta["camera"], "floor_row_px": 40, "wall_col_px": 4, "fps": 5}
    if i % 3 == 2:
        meta["feed"] = {"mode": "variable", "h0_cm": H0S[(i // 3) % len(H0S)]}
    else:
        meta["feed"] = {"mode": "fixed", "h_cm": HEIGHTS[(i // 3) % len(HEIGHTS)]}
    return meta


def _frames(folder: Path, i: int) -> Path:
    """Two 64x48 frames whose pixels spell i (a distinct video, hence sha256, per run)."""
    import cv2

    folder.mkdir(parents=True, exist_ok=True)
    for k in range(2):
        img = np.full((48, 64), 20 + 10 * k, np.uint8)
        img[0, :3] = (i & 255, (i >> 8) & 255, (i >> 16) & 255)
        cv2.imwrite(str(folder / f"f{k}.png"), img)
    return folder


def _summary(template: dict, meta: dict, i: int) -> dict:
    """The template's summary with this run's id, flux, h, X_c and t_c (from the paper's law)."""
    from ..analysis import model

    s = dict(template["summary"])
    F = FLUXES[i % len(FLUXES)] * (1.0 + 0.01 * ((i * 7) % 5 - 2))
    feed = meta["feed"]
    h = feed.get("h_cm") or 0.5 * feed["h0_cm"]
    xc = float(model.x_c_from_P_cm(P_S_CM15, F, h))
    s.update(run_id=meta["run_id"], mode=feed["mode"], F_in_cm2_s=F, h_cm=feed.get("h_cm"), h0_cm=feed.get("h0_cm"),
             X_c_cm=xc, t_c_s=float(model.t_c_from_P_s(P_S_CM15, F, h, s.get("theta_s_deg") or 33.5)))
    if i % 10:  # one run in ten keeps the template's self-check flags (5 fps: suspect), the others pass
        s["quality"] = {"status": "ok", "flags": []}
    return s


def _write_products(root, rid: str, template: dict, spec, stale: bool, snapshot: str) -> None:
    from ..pipeline import provenance as prov

    g = layout.run_group(root, rid)
    meta, ingest_attrs = dict(g.attrs["metadata"]), dict(g.attrs["ingest"])
    sha = ingest_attrs["video_sha256"]
    m_key = prov.measure_key(spec, sha, meta)
    a_key = prov.analysis_key(spec, m_key, meta, "older analysis" if stale else ingest_attrs.get("rig_log_sha256"))
    p = prov.build(spec, input_sha256=sha, m_key=m_key, a_key=a_key, input_snapshot=snapshot, measure_reused=False)
    layout.write_products(g, measure=template["measure"], series=template["series"],
                          summary=_summary(template, meta, int(rid.split("-")[1])), provenance=p, coords={},
                          measure_attrs=template["measure_attrs"])


def make_archive(path: Path, n_runs: int, workdir: Path, template: dict, *, start: int = 0, batch: int = 500,
                 log: Callable[[str], None] = lambda m: None) -> dict:
    """Runs `start`..`n_runs`-1 ingested into the archive at `path` (made when missing), every second
    one processed; returns the counts and the time it took."""
    from ..operations.ingest.run import plan_ingest, write_plan
    from ..inputs.metadata import validate_metadata
    from ..pipeline.spec import load_spec

    spec = load_spec("standard")
    arch = Archive.open(path, create=True)
    t0 = time.perf_counter()
    for a in range(start, n_runs, batch):
        ids = range(a, min(n_runs, a + batch))
        plans = [plan_ingest(_frames(workdir / "frames" / f"{i:05d}", i), None,
                             meta=validate_metadata(run_meta(template, i))) for i in ids]
        arch.write(f"bench: ingest runs {a}..{ids[-1]}", lambda root: [write_plan(root, p) for p in plans],
                   command="bench-ingest")
        snap = arch.head()

        def products(root) -> None:
            for i in ids:
                if i % 2 == 0:
                    _write_products(root, f"cat-{i:05d}", template, spec, stale=i % 20 == 0, snapshot=snap)

        arch.write(f"bench: products of runs {a}..{ids[-1]}", products, command="bench-process")
        log(f"catalog bench: {ids[-1] + 1}/{n_runs} runs ({time.perf_counter() - t0:.0f} s)")
    return {"runs": n_runs, "processed": (n_runs + 1) // 2, "make_s": round(time.perf_counter() - t0, 1)}


def _timed(cmd: list[str], env: dict) -> tuple[float, float]:
    """Wall and CPU (user + sys) seconds of one fresh process; raises when it fails."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t = time.perf_counter()
    r = subprocess.run(cmd, capture_output=True, text=True, env=env)
    wall = time.perf_counter() - t
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if r.returncode != 0:
        raise RuntimeError(f"catalog bench: {' '.join(cmd[2:])} failed: {r.stderr.strip()[-300:]}")
    return wall, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def commands(archive: Path, run_id: str) -> dict[str, list[str]]:
    """The commands timed, by name (`--json` output, so the table's formatting is not what is timed)."""
    a = ["--archive", str(archive)]
    return {"runs": ["runs", "--json", *a], "show": ["show", run_id, "--json", *a],
            "compare": ["compare", "--json", *a], "reprocess --dry-run": ["reprocess", "--dry-run", "--json", *a]}


def time_commands(archive: Path, run_id: str, *, repeat: int = 5, extra: dict | None = None) -> dict:
    """Median wall and CPU seconds of each command (fresh processes, the commands interleaved)."""
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(p for p in sys.path if p)}
    cmds = {**commands(archive, run_id), **(extra or {})}
    walls: dict[str, list[float]] = {k: [] for k in cmds}
    cpus: dict[str, list[float]] = {k: [] for k in cmds}
    for _ in range(repeat):
        for name, args in cmds.items():
            w, c = _timed([sys.executable, "-m", "heaparchive", *args], env)
            walls[name].append(w)
            cpus[name].append(c)
    return {k: {"wall_s": round(statistics.median(walls[k]), 3), "cpu_s": round(statistics.median(cpus[k]), 3),
                "wall_min_s": round(min(walls[k]), 3)} for k in cmds}
