"""The resident memory of one run over time, to tell a leak from a buffer filling up.

    PYTHONPATH=src python scripts/rss_timeline.py ARCHIVE RUN_ID [--workers N] [--every-s 0.005]

Computes the run's products as `heaparchive process` does (1 worker by default; forced, nothing
committed) in this process, after the bench worker's imports and glibc arena limit, while a thread
samples the RSS. Prints the RSS at the start, the peak and when it came, the RSS at the start and end
of each step (calibration, background model, the measuring pass, the analysis), at each tenth of the
measuring pass, and the memory Python and numpy hold then (tracemalloc, started with --traced: slower).
A leak grows with the frames; a decode-ahead buffer filling up stops at its bound
(docs/benchmarks.md, "Memory against frames").
"""

from __future__ import annotations

import argparse
import threading
import time


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("archive")
    ap.add_argument("run_id")
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--every-s", type=float, default=0.005)
    ap.add_argument("--traced", action="store_true", help="Also report tracemalloc's traced memory.")
    a = ap.parse_args(argv)

    from heaparchive import _malloc

    _malloc.limit_arenas()
    from heaparchive.bench.worker import _warm_imports

    _warm_imports()
    import tracemalloc

    import psutil

    from heaparchive.archive.location import scratch
    from heaparchive.archive.repo import Archive
    from heaparchive.pipeline import process, schedule, stages
    from heaparchive.pipeline.spec import load_spec

    proc = psutil.Process()
    samples: list[tuple[float, float, float]] = []
    marks: list[tuple[float, str, float]] = []
    t0 = time.perf_counter()
    done = threading.Event()

    def rss() -> float:
        return proc.memory_info().rss / 2**20

    def sample() -> None:
        while not done.is_set():
            traced = tracemalloc.get_traced_memory()[0] / 2**20 if a.traced else float("nan")
            samples.append((time.perf_counter() - t0, rss(), traced))
            time.sleep(a.every_s)

    def marked(owner, name: str, label: str):
        inner = getattr(owner, name)

        def wrapper(*args, **kw):
            marks.append((time.perf_counter() - t0, f"{label} start", rss()))
            try:
                return inner(*args, **kw)
            finally:
                marks.append((time.perf_counter() - t0, f"{label} end", rss()))
        setattr(owner, name, wrapper)

    marked(stages, "calibrate_run", "calibration")
    marked(stages, "build_setup", "background model")
    marked(stages, "analyse", "analysis")
    marked(schedule, "run_chunk", "task")  # a pass's tasks, as `schedule` runs them
    if a.traced:
        tracemalloc.start()
    arch = Archive.open(a.archive)
    spec = load_spec("standard")
    plan = process.plan_run(arch.read().root, a.run_id, spec, force=True)
    sampler = threading.Thread(target=sample, daemon=True)
    start = rss()
    sampler.start()
    with scratch(arch.location) as tmp:
        process.compute_run(arch, a.run_id, spec, plan, workers=a.workers, spill_dir=tmp)
    done.set()
    sampler.join()
    peak = max(samples, key=lambda s: s[1])
    print(f"RSS at the start {start:.0f} MB; peak {peak[1]:.0f} MB at {peak[0]:.2f} s of {samples[-1][0]:.2f} s")
    for t, label, r in marks:
        print(f"  {t:7.2f} s  {label:24s} {r:6.0f} MB")
    spans = [t for t, label, _ in marks if label.startswith("task")]
    if spans:
        lo, hi = spans[0], spans[-1]
        print("  measuring pass, by tenths: RSS MB" + (" (traced MB)" if a.traced else ""))
        for q in range(11):
            t = lo + (hi - lo) * q / 10
            s = min(samples, key=lambda s: abs(s[0] - t))
            print(f"    {10 * q:3d} %  {s[1]:6.0f}" + (f"  ({s[2]:.1f})" if a.traced else ""))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
