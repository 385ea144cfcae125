"""Where a batch's time goes (docs/benchmarks.md, "Issue 17, fourth round").

    PYTHONPATH=src python scripts/batch_timeline.py ARCHIVE RUN_ID [RUN_ID ...] [--workers 2]
    PYTHONPATH=src python scripts/batch_timeline.py ARCHIVE RUN_ID ... --lane

Processes the runs (forced, `standard`, committed to ARCHIVE: use a copy) after importing the
pipeline, and prints the wall and CPU seconds, then each run's start and end (seconds from the
call), its worker thread, and its setup, analysis and commit seconds. `--lane`: the runs one after
the other in this process, each decoding in its measuring thread as a run of a two-worker batch does;
start two lanes at once (`&`) to see what two runs side by side in separate processes cost.
"""

from __future__ import annotations

import argparse
import threading
import time


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("archive")
    ap.add_argument("run_ids", nargs="+")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--lane", action="store_true")
    args = ap.parse_args(argv)

    from heaparchive.archive.repo import Archive
    from heaparchive.pipeline import process as P
    from heaparchive.pipeline import schedule, stages, tasks  # noqa: F401  (imported before the clock starts)
    from heaparchive.pipeline.spec import load_spec

    spec = load_spec("standard")
    rows = []
    inner = P._process_run
    t0 = time.perf_counter()

    def timed(arch, rp, *a, **k):
        start = time.perf_counter() - t0
        r = inner(arch, rp, *a, **k)
        rows.append((start, time.perf_counter() - t0, threading.current_thread().name, rp.run_id,
                     *(r.timings.get(x, float("nan")) for x in ("setup_s", "analysis_s", "commit_s"))))
        return r

    P._process_run = timed
    try:
        t0, c0 = time.perf_counter(), time.process_time()
        if args.lane:
            arch = Archive.open(args.archive)
            lock = threading.Lock()
            for rp in P.plan(arch, args.run_ids, spec, force=True):
                P._process_run(arch, rp, spec, workers=1, scheduler=None, shared=True, progress_factory=None,
                               keep_going=False, commits=lock)
        else:
            P.process(args.archive, args.run_ids, spec, workers=args.workers, force=True, keep_going=False)
        wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    finally:
        P._process_run = inner
    print(f"wall {wall:.2f} s, CPU {cpu:.2f} s")
    for start, end, thread, rid, setup, analysis, commit in sorted(rows):
        print(f"{start:6.2f} {end:6.2f}  {thread:18s} {rid:44s} setup {setup:.2f}  analysis {analysis:.2f}  "
              f"commit {commit:.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
