"""Run the benchmark: scenes x settings, each measurement in its own process.

For every scene the runner generates (or reuses) the synthetic run, ingests it
into a bench archive inside the cache folder, extracts its video once (so the
timed runs find it in the archive's local cache), then, `repeat` times, for
each setting: a decode-only pass of the same file, then the setting's
`compute_run`. Decode-only passes are thereby interleaved with the runs they
are compared with, which keeps the wall/decode ratio honest on a noisy machine.
Nothing is committed to the archive by a measurement.
"""

from __future__ import annotations

import datetime as dt
import json
import os
import platform
import statistics
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

from .. import __version__
from ..errors import InputError
from . import suite as S
from .._json import finite_or_none
from ..study.accuracy import ERROR_KEYS, abs_errors, regime_ok

__all__ = ["run_bench", "errors_against_truth", "measure"]

LogFn = Callable[[str], None]
TIMEOUT_S = 3600.0


def _log_stderr(msg: str) -> None:
    sys.stderr.write(msg + "\n")
    sys.stderr.flush()


# ------------------------------------------------------------- measurements
def measure(job: dict, timeout_s: float = TIMEOUT_S, env: dict | None = None) -> dict:
    """Run one job in `python -m heaparchive.bench.worker` and return its JSON (`env`: the worker's
    environment, e.g. a PYTHONPATH to time another source tree: scripts/bench_pairs.py)."""
    cmd = [sys.executable, "-m", "heaparchive.bench.worker", json.dumps(job)]
    try:
        cp = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout_s, env=env)
    except subprocess.TimeoutExpired:
        return {"kind": job["kind"], "error": f"timed out after {timeout_s:g} s"}
    lines = [ln for ln in cp.stdout.splitlines() if ln.strip()]
    try:
        out = json.loads(lines[-1])
    except (IndexError, json.JSONDecodeError):
        tail = (cp.stderr or "").strip().splitlines()[-3:]
        return {"kind": job["kind"], "error": f"worker exited {cp.returncode}: " + " | ".join(tail)}
    if cp.returncode != 0 and "error" not in out:
        out["error"] = f"worker exited {cp.returncode}"
    return out


@dataclass
class _Prepared:
    cached: S.CachedScene
    run_id: str


def _prepare(scene: S.Scene, cache: Path, archive: Path, log: LogFn) -> _Prepared:
    from ..archive import layout
    from ..archive.repo import Archive
    from ..operations.ingest import ingest
    from ..pipeline.source import local_video

    cs = S.ensure_scene(scene, cache / "scenes", log)
    res = ingest(archive, cs.video, cs.meta, cs.rig_log)
    arch = Archive.open(archive)
    local_video(arch.location, layout.run_group(arch.read().root, res.run_id))  # warm the extraction cache
    return _Prepared(cs, res.run_id)


# -------------------------------------------------------------------- errors


def errors_against_truth(found: dict | None, truth: dict) -> tuple[dict, bool | None]:
    """Absolute errors of a run summary against the truth summary
    (`accuracy.abs_errors`), and whether the regimes agree. An error is None
    when it does not apply (no transition in the truth, e.g. a continuous run)
    or the pipeline gave no value; both are None without a summary."""
    if not found:
        return {k: None for k in ERROR_KEYS}, None
    return abs_errors(found, truth), regime_ok(found, truth)


# ---------------------------------------------------------------- the run
def _median(xs: list) -> float | None:
    xs = [x for x in xs if x is not None]
    return float(statistics.median(xs)) if xs else None


def _truth_brief(t: dict) -> dict:
    return {k: t.get(k) for k in ("mode", "regime", "F_in_cm2_s", "h_cm", "h0_cm", "X_c_cm", "X_c_min_cm", "t_c_s",
                                  "theta_s_deg", "t0_video_s", "t_open_s")}


def _found_brief(s: dict | None) -> dict | None:
    if not s:
        return None
    return {k: finite_or_none(s.get(k)) if k not in ("regime",) else s.get(k)
            for k in ("regime", "F_in_cm2_s", "h_cm", "X_c_cm", "X_c_min_cm", "t_c_s", "theta_s_deg", "t0_video_s")}


def cpu_floor_ratio(cpu_s: float | None, decode_s: float | None, cpus: int | None = None) -> float | None:
    """The smallest wall / decode-only ratio a run of `cpu_s` CPU seconds could
    reach: its CPU time spread perfectly over the machine's CPUs. A ratio
    target below it cannot be met without making the run cost less CPU."""
    cpus = cpus or os.cpu_count() or 1
    if cpu_s is None or not decode_s:
        return None
    return cpu_s / (cpus * decode_s)


def _result_row(prep: _Prepared, setting: S.Setting, runs: list[dict], decodes_paired: list[dict],
                decode_scene_s: float | None, decode_cpu_s: float | None = None) -> dict:
    cs = prep.cached
    ok = [r for r in runs if "error" not in r]
    wall = _median([r.get("wall_s") for r in ok])
    summary = ok[-1]["summary"] if ok else None
    err, regime_ok = errors_against_truth(summary, cs.truth)
    row: dict[str, Any] = {
        "scene": cs.scene.name, "setting": setting.name, "workers": setting.workers,
        "frames": cs.n_frames,
        "frames_decoded": ok[-1]["frames_decoded"] if ok else None,
        "wall_s": wall, "decode_only_s": decode_scene_s,
        "decode_only_paired_s": _median([d.get("wall_s") for d in decodes_paired if "error" not in d]),
        "ratio_to_decode": (wall / decode_scene_s) if wall is not None and decode_scene_s else None,
        "cpu_s": _median([r.get("cpu_s") for r in ok]),
        "decode_only_cpu_s": decode_cpu_s,
        "cpu_ratio_to_decode": None,
        "peak_rss_mb": _median([r.get("peak_rss_mb") for r in ok]),
        "rss_base_mb": _median([r.get("rss_base_mb") for r in ok]),
        "err": {k: err[k] for k in ("X_c_rel", "t_c_s", "theta_s_deg", "F_in_rel")},
        "err_extra": {k: err[k] for k in ("h_cm", "X_c_min_rel")},
        "regime": summary.get("regime") if summary else None,
        "regime_truth": cs.truth.get("regime"),
        "regime_ok": regime_ok,
        "width": cs.width, "height": cs.height,
        "wall_s_runs": [r.get("wall_s") for r in ok],
        "timings": ok[-1].get("timings") if ok else None,
        "fixed_s": _median([fixed_cost_s(r.get("timings")) for r in ok]),
        "found": _found_brief(summary),
        "repeat": len(runs),
    }
    if row["cpu_s"] is not None and decode_cpu_s:
        row["cpu_ratio_to_decode"] = row["cpu_s"] / decode_cpu_s
    row["cpu_floor_ratio"] = cpu_floor_ratio(row["cpu_s"], decode_scene_s)
    row.update(per_frame_costs(row))
    errs = [r["error"] for r in runs if "error" in r]
    if errs:
        row["error"] = errs[-1]
    return row


def per_frame_costs(row: dict) -> dict:
    """A row's three costs against decode-only's cost of one frame (decode-only decodes every frame):
    `marginal_cpu_ratio`, the CPU a decoded frame costs (the run's CPU less its fixed steps, over the frames
    decoded) over decode-only's CPU a frame; `fixed_frames`, the fixed cost in frames of decode-only's
    wall (what a run pays whatever its length); and the whole run's wall ratio (`ratio_to_decode`)."""
    n, nd = row.get("frames"), row.get("frames_decoded")
    cpu, fixed, dcpu, dwall = row.get("cpu_s"), row.get("fixed_s"), row.get("decode_only_cpu_s"), row.get("decode_only_s")
    out: dict[str, Any] = {"decode_cpu_ms_per_frame": 1e3 * dcpu / n if dcpu and n else None,
                           "marginal_cpu_ms_per_frame": None, "marginal_cpu_ratio": None, "fixed_frames": None}
    if cpu is not None and fixed is not None and nd:
        out["marginal_cpu_ms_per_frame"] = 1e3 * max(cpu - fixed, 0.0) / nd
        if out["decode_cpu_ms_per_frame"]:
            out["marginal_cpu_ratio"] = out["marginal_cpu_ms_per_frame"] / out["decode_cpu_ms_per_frame"]
    if fixed is not None and dwall and n:
        out["fixed_frames"] = fixed / (dwall / n)
    return out


#: the steps of a run whose time does not grow with its frames (pipeline.process timings)
FIXED_STEPS = ("extract_s", "setup_s", "analysis_s")


def fixed_cost_s(timings: dict | None) -> float | None:
    """A run's fixed cost: copying the video out, the calibration and background model
    (`setup_s` runs from before the calibration), and the analysis. The commit is not
    in it: a measurement commits nothing (docs/benchmarks.md gives it apart)."""
    if not timings or any(timings.get(k) is None for k in FIXED_STEPS):
        return None
    return float(sum(timings[k] for k in FIXED_STEPS))


@dataclass(frozen=True)
class _Place:
    """Where a bench run works: its output folder, the scene cache, the bench archive, and its log."""

    out: Path
    cache: Path
    archive: Path
    log: LogFn


def _run_matrix(preps: list[_Prepared], settings: tuple[S.Setting, ...], specs: dict[str, dict], place: _Place, *,
                repeat: int, label: str) -> list[dict]:
    total = len(preps) * len(settings) * repeat
    k = 0
    rows = []
    archive, log = place.archive, place.log
    for prep in preps:
        runs: dict[str, list[dict]] = {s.name: [] for s in settings}
        dec: dict[str, list[dict]] = {s.name: [] for s in settings}
        # decode-only as the one-worker pipeline decodes all-intra video (several decoders)
        split: dict[str, list[dict]] = {s.name: [] for s in settings}
        intra = True
        for _ in range(repeat):
            for s in settings:
                k += 1
                d = measure({"kind": "decode", "archive": str(archive), "run_id": prep.run_id})
                if intra:
                    d2 = measure({"kind": "decode", "archive": str(archive), "run_id": prep.run_id,
                                  "decoders": "intra"})
                    intra = "skipped" not in d2
                    if intra:
                        split[s.name].append(d2)
                r = measure({"kind": "process", "archive": str(archive), "run_id": prep.run_id,
                             "spec": specs[s.name], "workers": s.workers})
                dec[s.name].append(d)
                runs[s.name].append(r)
                msg = (f"[{label} {k}/{total}] {prep.cached.scene.name} / {s.name}: "
                       f"wall {_fmt_s(r.get('wall_s'))}, decode-only {_fmt_s(d.get('wall_s'))}")
                if "error" in r:
                    msg += f"  FAILED: {r['error']}"
                log(msg)
        rows += _scene_rows(prep, settings, runs, dec, split)
    return rows


def _scene_rows(prep: _Prepared, settings: tuple[S.Setting, ...], runs: dict[str, list[dict]],
                dec: dict[str, list[dict]], split: dict[str, list[dict]]) -> list[dict]:
    """One row per setting of a scene, against the scene's decode-only baseline: the
    faster of the single-decoder and the split-decoder (all-intra) decode-only passes."""
    decode_scene = _median([d.get("wall_s") for ds in dec.values() for d in ds if "error" not in d])
    decode_cpu = _median([d.get("cpu_s") for ds in dec.values() for d in ds if "error" not in d])
    ok_split = [d for ds in split.values() for d in ds if "error" not in d]
    split_s = _median([d.get("wall_s") for d in ok_split])
    baseline = {"single_decoder_s": decode_scene, "split_decoders_s": split_s}
    if split_s is not None and decode_scene is not None and split_s < decode_scene:
        # the faster decode-only is the baseline (the one-worker pipeline decodes this video that way)
        decode_scene = split_s
        decode_cpu = _median([d.get("cpu_s") for d in ok_split])
        dec = split
    rows = []
    for s in settings:
        row = _result_row(prep, s, runs[s.name], dec[s.name], decode_scene, decode_cpu)
        row["decode_only_by_decoder"] = baseline
        rows.append(row)
    return rows


def _fmt_s(v) -> str:
    return "-" if v is None else f"{v:.2f} s"


def _scaling_rows(matrix: list[dict]) -> list[dict]:
    out = []
    for r in matrix:
        px = r["width"] * r["height"]
        wall = r["wall_s"]
        n = r["frames"]
        out.append({"scene": r["scene"], "width": r["width"], "height": r["height"], "frames": n,
                    "frames_decoded": r["frames_decoded"], "wall_s": wall, "decode_only_s": r["decode_only_s"],
                    "ratio_to_decode": r["ratio_to_decode"], "cpu_s": r["cpu_s"],
                    "cpu_ratio_to_decode": r["cpu_ratio_to_decode"], "peak_rss_mb": r["peak_rss_mb"],
                    "ms_per_frame": (1e3 * wall / n) if wall else None,
                    "ns_per_pixel": (1e9 * wall / (n * px)) if wall else None,
                    **({"error": r["error"]} if "error" in r else {})})
    return out


def _profile(name: str, spec: dict, place: _Place, *, quick: bool) -> dict:
    """One pyinstrument-profiled `standard` run (1 worker) of the scene `name`."""
    try:
        import pyinstrument  # noqa: F401
    except ImportError:
        raise InputError("bench --profile needs pyinstrument (pip install pyinstrument, or the [dev] extra)") from None
    known = S.FULL_SCENES + S.TINY_SCENES + S.scaling_scenes(quick)
    scene = S.select(known, [name], "scene")[0]
    prep = _prepare(scene, place.cache, place.archive, place.log)
    target = place.out / f"profile-{scene.name}.txt"
    r = measure({"kind": "process", "archive": str(place.archive), "run_id": prep.run_id, "spec": spec,
                 "workers": 1, "profile": str(target)})
    place.log(f"[profile] {scene.name} / standard: wall {_fmt_s(r.get('wall_s'))} (profiled) -> {target}")
    doc = {"scene": scene.name, "setting": "standard", "workers": 1, "frames": prep.cached.n_frames,
           "wall_s_profiled": r.get("wall_s"), "text": str(target) if target.is_file() else None,
           "timings": r.get("timings")}
    if "error" in r:
        doc["error"] = r["error"]
    return doc


def _machine() -> dict:
    import psutil

    return {"cpus": os.cpu_count(), "memory_gb": round(psutil.virtual_memory().total / 2**30, 1),
            "platform": platform.platform(), "python": platform.python_version(), "heaparchive": __version__,
            "code": _code_state(), "load_avg_1m": _load()}


def _load() -> float | None:
    try:
        return round(os.getloadavg()[0], 2)
    except OSError:
        return None


def _code_state() -> dict | None:
    """The git commit of the source tree and whether it has uncommitted changes (None outside a checkout)."""
    src = Path(__file__).resolve().parents[1]
    try:
        head = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=src, capture_output=True, text=True,
                              timeout=10)
        if head.returncode != 0:
            return None
        st = subprocess.run(["git", "status", "--porcelain", "--", "."], cwd=src, capture_output=True, text=True,
                            timeout=10)
    except (OSError, subprocess.SubprocessError):
        return None
    changed = [ln[3:] for ln in st.stdout.splitlines() if ln.strip()]
    return {"commit": head.stdout.strip(), "uncommitted_files": len(changed)}


def run_bench(out: str | Path = "bench-out", *, scenes: list[str] | None = None, settings: list[str] | None = None,
              quick_suite: bool = False, repeat: int = 1, scaling: bool = False, suite: bool = True,
              cache: str | Path | None = None, profile: str | None = None, batch: bool = False,
              lab: bool = False, log: LogFn | None = _log_stderr) -> dict:
    """Run the suite (and optionally the scaling table, and a pyinstrument
    profile of `standard` on the scene named `profile`); write bench.json,
    bench.txt and bench.png (and profile-<scene>.txt) into `out`; return the
    JSON document."""
    if repeat < 1:
        raise InputError(f"bench: --repeat must be >= 1, got {repeat}")
    place = _open_place(out, cache, log or (lambda _m: None))
    the_scenes, the_settings, specs, std = _choose(quick_suite, scenes, settings, suite)

    t_start = time.perf_counter()
    load_start = _load()
    started = dt.datetime.now(dt.timezone.utc).isoformat(timespec="seconds")
    results: list[dict] = []
    suite_preps = [_prepare(sc, place.cache, place.archive, place.log) for sc in the_scenes] if the_settings else []
    if suite_preps:
        results = _run_matrix(suite_preps, the_settings, specs, place, repeat=repeat, label="suite")

    profile_doc = None
    if profile:
        profile_doc = _profile(profile, specs["standard"], place, quick=quick_suite)

    scaling_rows = None
    if scaling:
        sc_scenes = S.scaling_scenes(quick_suite)
        preps = [_prepare(sc, place.cache, place.archive, place.log) for sc in sc_scenes]
        scaling_rows = _scaling_rows(_run_matrix(preps, std, specs, place, repeat=repeat, label="scaling"))

    batch_doc = _batch(suite_preps, results, specs["standard"], place, quick=quick_suite) if batch else None
    lab_doc = None
    if lab:
        from .lab import run_lab

        lab_doc = run_lab(place, repeat)

    doc: dict[str, Any] = {
        "results": results,
        "scaling": scaling_rows,
        "batch": batch_doc,
        "lab": lab_doc,
        "profile": profile_doc,
        "settings": [{"name": s.name, "base": s.base, "changes": s.changes, "workers": s.workers, "note": s.note}
                     for s in the_settings],
        "scenes": [{"name": p.cached.scene.name, "params": p.cached.scene.params, "note": p.cached.scene.note,
                    "frames": p.cached.n_frames, "run_id": p.run_id, "truth": _truth_brief(p.cached.truth)}
                   for p in suite_preps],
        "repeat": repeat, "quick_suite": quick_suite,
        "decode_only": {"function": "heaparchive.inputs.video.read_frames", "output": "grey uint8",
                        "threads": _decode_threads()},
        "machine": _machine(), "started": started,
        "elapsed_s": None,
    }
    doc["machine"]["load_avg_1m_start"] = load_start
    return _finish(doc, place.out, t_start)


def _batch(suite_preps: list[_Prepared], results: list[dict], spec: dict, place: _Place, *, quick: bool) -> dict:
    """`process` of the suite's runs plus one more of the scaling scenes (8 runs of 915-9000 frames with the
    full suite), forced, with 2 workers and with 1, against the sum of the runs' decode-only times (each
    scene's own baseline, as in the results)."""
    extra = [sc for sc in S.scaling_scenes(quick) if sc.name in ("scale-640x480-3000", "scale-480x360-360")]
    preps = list(suite_preps) + [_prepare(sc, place.cache, place.archive, place.log) for sc in extra]
    decode = {r["scene"]: r["decode_only_s"] for r in results if r.get("decode_only_s") is not None}
    total = 0.0
    for p in preps:
        name = p.cached.scene.name
        if name not in decode:
            ds = [measure({"kind": "decode", "archive": str(place.archive), "run_id": p.run_id}) for _ in range(2)]
            decode[name] = _median([d.get("wall_s") for d in ds if "error" not in d])
        total += decode[name] or float("nan")
    ids = [p.run_id for p in preps]
    out: dict[str, Any] = {"runs": len(ids), "frames": sum(p.cached.n_frames for p in preps),
                           "scenes": [p.cached.scene.name for p in preps], "decode_only_sum_s": total}
    for workers, key in ((2, ""), (1, "_1w")):
        r = measure({"kind": "batch", "archive": str(place.archive), "run_ids": ids, "spec": spec,
                     "workers": workers}, timeout_s=TIMEOUT_S * len(ids))
        place.log(f"[batch] {len(ids)} runs, {workers} worker(s): wall {_fmt_s(r.get('wall_s'))}, "
                  f"decode-only sum {_fmt_s(total)}" + (f"  FAILED: {r['error']}" if "error" in r else ""))
        out[f"wall{key}_s"], out[f"cpu{key}_s"] = r.get("wall_s"), r.get("cpu_s")
        if key == "":
            out["commit_s"], out["peak_rss_mb"] = r.get("commit_s"), r.get("peak_rss_mb")
        if "error" in r:
            out["error"] = r["error"]
    w = out.get("wall_s")
    out["ratio_to_decode_sum"] = w / total if w and total == total and total > 0 else None
    return out


def _open_place(out: str | Path, cache: str | Path | None, log: LogFn) -> _Place:
    """The output folder (created; refused when it is a file), the scene cache and the bench archive in it."""
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise InputError(f"bench: --out {str(out)!r} exists and is not a folder")
    out.mkdir(parents=True, exist_ok=True)
    cache = Path(cache) if cache is not None else out / "cache"
    return _Place(out=out, cache=cache, archive=cache / "archive", log=log)


def _choose(quick_suite: bool, scenes: list[str] | None, settings: list[str] | None,
            suite: bool) -> tuple[tuple[S.Scene, ...], tuple[S.Setting, ...], dict[str, dict], tuple[S.Setting, ...]]:
    """The scenes and settings to run, their spec dicts (always with `standard`),
    and the `standard` setting; every spec is validated before any work."""
    all_scenes = S.TINY_SCENES if quick_suite else S.FULL_SCENES
    the_scenes = S.select(all_scenes, scenes, "scene") if suite else ()
    default_settings = [s for s in S.SETTINGS if s.name in S.TINY_SETTINGS] if quick_suite else list(S.SETTINGS)
    the_settings = S.select(S.SETTINGS, settings, "setting") if settings else tuple(default_settings)
    specs = {s.name: S.spec_dict(s) for s in the_settings}
    std = S.select(S.SETTINGS, ["standard"], "setting")
    specs.setdefault("standard", S.spec_dict(std[0]))
    for s in the_settings:
        S.build_spec(s)
    return the_scenes, the_settings, specs, std


def _finish(doc: dict[str, Any], out: Path, t_start: float) -> dict:
    """Add the targets and the elapsed time, write bench.json, bench.txt and bench.png; return the clean doc."""
    from . import report

    results, profile_doc = doc["results"], doc["profile"]
    doc["targets"] = report.targets(doc)
    doc["elapsed_s"] = round(time.perf_counter() - t_start, 1)
    doc = report.clean(doc)
    files = {"json": out / "bench.json", "table": out / "bench.txt"}
    if results:
        files["plot"] = out / "bench.png"
    if profile_doc and profile_doc.get("text"):
        files["profile"] = Path(profile_doc["text"])
    doc["files"] = {k: str(v) for k, v in files.items()}
    if results:
        report.plot(doc, files["plot"])
    files["table"].write_text(report.format_text(doc) + "\n")
    files["json"].write_text(json.dumps(doc, indent=2, allow_nan=False) + "\n")
    return doc


def _decode_threads() -> int:
    from .worker import DECODE_THREADS

    return DECODE_THREADS

