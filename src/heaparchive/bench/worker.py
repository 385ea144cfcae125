"""One benchmark measurement in a fresh process, so each peak RSS is its own.

    python -m heaparchive.bench.worker '{"kind": "process", "archive": ..., "run_id": ..., "spec": {...}, "workers": 1}'
    python -m heaparchive.bench.worker '{"kind": "decode", "archive": ..., "run_id": ...}'
    python -m heaparchive.bench.worker '{"kind": "batch", "archive": ..., "run_ids": [...], "spec": {...}, "workers": 2}'

Prints one JSON object on the last line of stdout. The heavy modules are
imported (and dask's first-compute import of `distributed` paid) before the
clock starts, so the wall time is the work only; the peak
RSS (`ru_maxrss`) is that of the whole process, imports included, and the RSS
just before the work is reported as `rss_base_mb`.

With ``"profile": PATH`` the `process` run is profiled with pyinstrument
(a dev dependency) and the text report written to PATH.

`process` times `compute_run` (extraction from the archive is warmed by the
runner beforehand, so it is a cache hit); `decode` times `read_frames` over
every frame of the same cached file with the decoder settings the pipeline
uses for one worker (grey output, FFmpeg threads chosen by FFmpeg).
"""

from __future__ import annotations

import functools
import json
import resource
import sys
import time
import traceback

from heaparchive._json import dumps, json_default

#: threads= passed to read_frames for the decode-only baseline (0 = FFmpeg's choice: the fastest
#: decode-only setting on the bench scenes; with one worker compute_run tries it against
#: single-threaded decoding, pipeline.decoder_tuning).
DECODE_THREADS = 0


def _rss_now_mb() -> float:
    import psutil

    return psutil.Process().memory_info().rss / 2**20


def _peak_mb() -> float:
    # Linux reports ru_maxrss in KiB (macOS in bytes)
    v = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return v / 2**20 if sys.platform == "darwin" else v / 1024


def _cpu_s() -> float:
    """User + system CPU time of this process so far (all threads)."""
    r = resource.getrusage(resource.RUSAGE_SELF)
    return r.ru_utime + r.ru_stime


def _warm_imports() -> None:
    import av  # noqa: F401
    import cv2  # noqa: F401
    import dask  # noqa: F401
    import dask.callbacks  # noqa: F401
    import numpy  # noqa: F401

    from heaparchive.analysis import _field, events, transition  # noqa: F401
    from heaparchive.measure import measure_frames  # noqa: F401
    from heaparchive.pipeline import process, schedule, stages, tasks  # noqa: F401

    # dask imports `distributed` (~0.3 s) on its first compute: a once-per-process
    # cost, not a per-run one, so pay it before the clock starts
    dask.compute(dask.delayed(int)(1), scheduler="sync")
    dask.compute(dask.delayed(int)(1), scheduler="threads", num_workers=2)


def _open(job: dict):
    from heaparchive.archive import layout
    from heaparchive.archive.repo import Archive
    from heaparchive.pipeline.source import local_video

    arch = Archive.open(job["archive"])
    g = layout.run_group(arch.read().root, job["run_id"])
    return arch, g, layout.video_info(g), local_video(arch.location, g)


def run_decode(job: dict) -> dict:
    """Decode every frame. `decoders` > 1 or "intra": that many single-threaded decoders, as the
    one-worker pipeline decodes the video when it splits it ("intra": `execution.INTRA_DECODERS` of
    them): on alternate blocks of all-intra video (`DecodeAhead.split`), on alternate spans from seek
    points of inter-coded video whose seek points allow it (`DecodeAhead.spans`); else `skipped`."""
    import numpy as np

    from heaparchive.inputs.video import is_intra, read_frames, read_spans
    from heaparchive.pipeline.decode_ahead import DecodeAhead, keyframe_spans, span_frames
    from heaparchive.pipeline.execution import spans_fit

    _, _, info, path = _open(job)
    threads = int(job.get("threads", DECODE_THREADS))
    decoders = job.get("decoders", 1)
    if decoders == "intra":  # as many as the one-worker pipeline uses
        from heaparchive.pipeline.execution import INTRA_DECODERS

        decoders = INTRA_DECODERS
    decoders = int(decoders)
    if decoders > 1 and not (is_intra(info) or spans_fit(info)):
        return {"kind": "decode", "skipped": "neither all-intra nor seek points close enough", "decoders": decoders}
    base = _rss_now_mb()
    c = _cpu_s()
    t = time.perf_counter()
    n = 0
    if decoders > 1 and is_intra(info):
        frames = DecodeAhead.split(lambda idx, st: read_frames(path, info, indices=idx, threads=1, stats=st),
                                   np.arange(info.n_frames), decoders)
    elif decoders > 1:
        spans = keyframe_spans(np.arange(info.n_frames), info.keyframe, span_frames(info.width, info.height))
        frames = DecodeAhead.spans(lambda sp, st: read_spans(path, info, sp, stats=st), spans, decoders)
    else:
        frames = read_frames(path, info, 0, None, threads=threads)
    for _ in frames:
        n += 1
    wall = time.perf_counter() - t
    return {"kind": "decode", "wall_s": wall, "cpu_s": _cpu_s() - c, "frames": info.n_frames, "frames_decoded": n,
            "threads": threads if decoders == 1 else 1, "decoders": decoders, "peak_rss_mb": _peak_mb(),
            "rss_base_mb": base}


def run_process(job: dict) -> dict:
    from heaparchive.archive.location import scratch
    from heaparchive.pipeline.process import compute_run, plan_run
    from heaparchive.pipeline.spec import parse_spec

    spec = parse_spec(job["spec"], source="bench")
    arch, g, info, _ = _open(job)
    rp = plan_run(arch.read().root, job["run_id"], spec, force=True)
    workers = int(job.get("workers", 1))
    profiler = None
    if job.get("profile"):
        from pyinstrument import Profiler

        profiler = Profiler(interval=float(job.get("profile_interval_s", 0.001)))
    base = _rss_now_mb()
    c = _cpu_s()
    if profiler is not None:
        profiler.start()
    t = time.perf_counter()
    with scratch(arch.location) as tmp:  # as `process` does: space-time products spilled to files
        _, _, summary, timings = compute_run(arch, job["run_id"], spec, rp, workers=workers, spill_dir=tmp)
    wall = time.perf_counter() - t
    cpu = _cpu_s() - c
    if profiler is not None:
        profiler.stop()
        from pathlib import Path

        Path(job["profile"]).write_text(profiler.output_text(unicode=False, color=False, show_all=False))
    timings = {k: (float(v) if isinstance(v, (int, float)) else v) for k, v in timings.items()}
    return {"kind": "process", "wall_s": wall, "cpu_s": cpu, "frames": info.n_frames,
            "frames_decoded": int(timings.get("frames_decoded", 0)), "workers": workers,
            "peak_rss_mb": _peak_mb(), "rss_base_mb": base, "timings": timings, "summary": summary}


def run_batch(job: dict) -> dict:
    """`process` of several runs at once (forced, committed), as `reprocess` of that many stale runs does."""
    from heaparchive.pipeline.process import process
    from heaparchive.pipeline.spec import parse_spec

    spec = parse_spec(job["spec"], source="bench")
    workers = int(job.get("workers", 2))
    base = _rss_now_mb()
    c = _cpu_s()
    t = time.perf_counter()
    reports = process(job["archive"], list(job["run_ids"]), spec, workers=workers, force=True)
    wall = time.perf_counter() - t
    failed = [f"{r.run_id}: {r.error}" for r in reports if r.status == "failed"]
    out = {"kind": "batch", "wall_s": wall, "cpu_s": _cpu_s() - c, "workers": workers, "runs": len(reports),
           "frames_decoded": int(sum(r.frames_decoded for r in reports)), "peak_rss_mb": _peak_mb(),
           "rss_base_mb": base,
           "commit_s": [round(float(r.timings.get("commit_s", 0.0)), 3) for r in reports]}
    if failed:
        out["error"] = "; ".join(failed)
    return out


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    job = json.loads(argv[0] if argv else sys.stdin.read())
    from heaparchive._malloc import limit_arenas

    limit_arenas()  # as the CLI does, before any thread starts
    try:
        _warm_imports()
        fn = {"decode": run_decode, "process": run_process, "batch": run_batch}[job["kind"]]
        out = fn(job)
    except Exception as e:  # reported, not raised: the bench goes on with the next measurement
        out = {"kind": job.get("kind"), "error": f"{type(e).__name__}: {e}", "traceback": traceback.format_exc(),
               "peak_rss_mb": _peak_mb()}
    sys.stdout.write("\n" + dumps(out, default=functools.partial(json_default, fallback=str), allow_nan=True) + "\n")
    sys.stdout.flush()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
