"""Runs as a lab records them (issue 27): whole `heaparchive process` in a fresh process against decode-only.

The suite's rows time `compute_run` with the imports paid before the clock starts. What a user waits for
is the command: a fresh interpreter, its imports, the calibration, the passes, the analysis and the commit.
Here each long scene (`suite.LONG_SCENES`) is timed that way (`heaparchive process RUN --force`, standard
and quick), beside decode-only of the same file (`worker` "decode": FFmpeg's threads, no imports counted),
alternated `repeat` times and reported best of N (the noise of a shared machine only adds). The batch is
`process --all --workers 2 --force` over `suite.LAB_BATCH` (9 runs of ~1000 frames at 512x384) in an
archive of its own, against the sum of the runs' decode-only walls.
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any, Callable

from . import suite as S
from .runner import TIMEOUT_S, measure

__all__ = ["run_cli", "lab_runs", "lab_batch"]

LogFn = Callable[[str], None]


def run_cli(argv: list[str], timeout_s: float = TIMEOUT_S) -> dict:
    """`python -m heaparchive ARGV` in a fresh process: its wall, its own CPU (user + system, all threads)
    and peak RSS (`os.wait4`: this child's alone), and its exit code."""
    with tempfile.TemporaryFile() as out, tempfile.TemporaryFile() as err:
        t = time.perf_counter()
        p = subprocess.Popen([sys.executable, "-m", "heaparchive", *argv], stdout=out, stderr=err)
        deadline = t + timeout_s
        while True:
            pid, status, ru = os.wait4(p.pid, os.WNOHANG)
            if pid:
                break
            if time.perf_counter() > deadline:
                p.kill()
                pid, status, ru = os.wait4(p.pid, 0)
                return {"error": f"timed out after {timeout_s:g} s"}
            time.sleep(0.005)
        wall = time.perf_counter() - t
        p.returncode = os.waitstatus_to_exitcode(status)
        res = {"wall_s": wall, "cpu_s": ru.ru_utime + ru.ru_stime, "peak_rss_mb": ru.ru_maxrss / 1024,
               "exit_code": p.returncode}
        if p.returncode != 0:
            err.seek(0)
            res["error"] = err.read().decode(errors="replace").strip().splitlines()[-1:] or ["exit"]
            res["error"] = res["error"][0]
        return res


def _best(rows: list[dict], key: str = "wall_s") -> dict | None:
    ok = [r for r in rows if "error" not in r and r.get(key) is not None]
    return min(ok, key=lambda r: r[key]) if ok else None


def _summary(archive: Path, run_id: str) -> dict | None:
    """The run's stored summary (what `show --json` prints)."""
    from ..archive import layout
    from ..archive.repo import Archive

    return layout.run_info(Archive.open(archive).read().root, run_id)["summary"]


def _errors(found: dict | None, truth: dict) -> dict:
    from .runner import errors_against_truth

    err, ok = errors_against_truth(found, truth)
    return {"X_c_rel": err.get("X_c_rel"), "t_c_s": err.get("t_c_s"), "regime_ok": ok}


def _one_scene(prep, archive: Path, repeat: int, log: LogFn) -> dict:
    """Decode-only, whole standard and whole quick `process` of one long scene, alternated `repeat` times."""
    dec, std, quick = [], [], []
    a = str(archive)
    summaries = {}
    for _ in range(repeat):
        dec.append(measure({"kind": "decode", "archive": a, "run_id": prep.run_id}))
        for pipe, rows in (("standard", std), ("quick", quick)):
            rows.append(run_cli(["process", prep.run_id, "--force", "--archive", a, "--pipeline", pipe]))
            summaries[pipe] = _summary(archive, prep.run_id)
        log(f"[lab] {prep.cached.scene.name}: decode-only {dec[-1].get('wall_s', float('nan')):.2f} s, "
            f"process {std[-1].get('wall_s', float('nan')):.2f} s, quick {quick[-1].get('wall_s', float('nan')):.2f} s"
            f" (load {os.getloadavg()[0]:.1f})")
    d, s, q = _best(dec), _best(std), _best(quick)
    row: dict[str, Any] = {"scene": prep.cached.scene.name, "frames": prep.cached.n_frames,
                           "width": prep.cached.width, "height": prep.cached.height, "repeat": repeat,
                           "decode_only_s": d and d["wall_s"], "decode_only_cpu_s": d and d["cpu_s"],
                           "process_s": s and s["wall_s"], "process_cpu_s": s and s["cpu_s"],
                           "process_peak_rss_mb": s and s["peak_rss_mb"],
                           "quick_s": q and q["wall_s"], "quick_cpu_s": q and q["cpu_s"],
                           "process_s_runs": [r.get("wall_s") for r in std],
                           "decode_only_s_runs": [r.get("wall_s") for r in dec],
                           "quick_s_runs": [r.get("wall_s") for r in quick],
                           "err_standard": _errors(summaries.get("standard"), prep.cached.truth),
                           "err_quick": _errors(summaries.get("quick"), prep.cached.truth),
                           "calibration_rectified": ((summaries.get("standard") or {}).get("calibration") or {})
                           .get("rectified")}
    if d and s:
        row["ratio_to_decode"] = s["wall_s"] / d["wall_s"]
        row["cpu_ratio_to_decode"] = s["cpu_s"] / d["cpu_s"]
    if s and q:
        row["quick_speedup"] = s["wall_s"] / q["wall_s"]
    errs = [r["error"] for r in dec + std + quick if "error" in r]
    if errs:
        row["error"] = errs[-1]
    return row


def lab_runs(preps: list, archive: Path, repeat: int, log: LogFn) -> list[dict]:
    """One row per long scene; a rolled scene's row also gives its cost against the level one of the same
    size (`rolled_over_level`: process wall over the level scene's)."""
    rows = [_one_scene(p, archive, repeat, log) for p in preps]
    by = {r["scene"]: r for r in rows}
    for r in rows:
        level = by.get(r["scene"].removesuffix("-rolled")) if r["scene"].endswith("-rolled") else None
        if level and level.get("process_s") and r.get("process_s"):
            r["rolled_over_level"] = r["process_s"] / level["process_s"]
    return rows


def lab_batch(cache: Path, repeat: int, log: LogFn) -> dict:
    """`process --all --workers 2 --force` over `suite.LAB_BATCH` in an archive of its own, best of
    `repeat`, against the sum of each run's best decode-only wall."""
    from .runner import _prepare

    archive = cache / "lab-batch-archive"
    preps = [_prepare(sc, cache, archive, log) for sc in S.LAB_BATCH]
    dec = {p.run_id: [] for p in preps}
    walls = []
    for _ in range(repeat):
        for p in preps:
            dec[p.run_id].append(measure({"kind": "decode", "archive": str(archive), "run_id": p.run_id}))
        walls.append(run_cli(["process", "--all", "--workers", "2", "--force", "--archive", str(archive)],
                             timeout_s=TIMEOUT_S * len(preps)))
        log(f"[lab batch] {len(preps)} runs, 2 workers: {walls[-1].get('wall_s', float('nan')):.2f} s "
            f"(load {os.getloadavg()[0]:.1f})")
    bests = [_best(v) for v in dec.values()]
    total = sum(b["wall_s"] for b in bests if b) if all(bests) else None
    w = _best(walls)
    out = {"runs": len(preps), "frames": sum(p.cached.n_frames for p in preps), "decode_only_sum_s": total,
           "wall_s": w and w["wall_s"], "cpu_s": w and w["cpu_s"], "peak_rss_mb": w and w["peak_rss_mb"],
           "wall_s_runs": [r.get("wall_s") for r in walls], "repeat": repeat}
    if w and total:
        out["ratio_to_decode_sum"] = w["wall_s"] / total
    errs = [r["error"] for r in walls if "error" in r]
    if errs:
        out["error"] = errs[-1]
    return out


def run_lab(place, repeat: int, scenes: list[str] | None = None) -> dict:
    """The lab section of a bench document: `runs` (the long scenes) and `batch`."""
    from .runner import _prepare

    chosen = S.select(S.LONG_SCENES, scenes, "lab scene") if scenes else S.LONG_SCENES
    preps = [_prepare(sc, place.cache, place.archive, place.log) for sc in chosen]
    return {"runs": lab_runs(preps, place.archive, repeat, place.log),
            "batch": lab_batch(place.cache, repeat, place.log), "load_avg_1m_end": os.getloadavg()[0]}
