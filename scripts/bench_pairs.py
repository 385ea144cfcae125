"""Two source trees timed against each other, interleaved, on the same runs (docs/benchmarks.md).

    python scripts/bench_pairs.py ARCHIVE OLD_SRC NEW_SRC RUN_ID [RUN_ID ...] [--pairs 3] [--workers 1]
    python scripts/bench_pairs.py ARCHIVE OLD_SRC NEW_SRC RUN_ID ... --batch [--workers 2]

OLD_SRC and NEW_SRC are `src` folders (a git worktree of the older commit, and this one). Each
measurement is one fresh `heaparchive.bench.worker` process with PYTHONPATH set to the tree: `process`
of one run (`standard`, nothing committed) or, with --batch, `process` of all the runs together
(forced, committed to ARCHIVE: use a copy). The trees alternate, old first, `--pairs` times; printed
per measurement: wall and CPU seconds, peak RSS, and whether the run's summary equals the first
tree's (the products of a speed change must not move).
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path

from heaparchive.bench import suite
from heaparchive.bench.runner import measure


def _job(args, run_ids: list[str]) -> dict:
    spec = suite.spec_dict(suite.select(suite.SETTINGS, ["standard"], "setting")[0])
    if args.batch:
        return {"kind": "batch", "archive": str(args.archive), "run_ids": run_ids, "spec": spec,
                "workers": args.workers}
    return {"kind": "process", "archive": str(args.archive), "run_id": run_ids[0], "spec": spec,
            "workers": args.workers}


def _measure(src: Path, job: dict) -> dict:
    return measure(job, env={**os.environ, "PYTHONPATH": str(src)})


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("archive", type=Path)
    ap.add_argument("old_src", type=Path)
    ap.add_argument("new_src", type=Path)
    ap.add_argument("run_ids", nargs="+")
    ap.add_argument("--pairs", type=int, default=3)
    ap.add_argument("--workers", type=int, default=None, help="default: 1, or 2 with --batch")
    ap.add_argument("--batch", action="store_true")
    args = ap.parse_args(argv)
    args.workers = args.workers or (2 if args.batch else 1)
    groups = [args.run_ids] if args.batch else [[r] for r in args.run_ids]
    same = True
    print("run\ttree\twall_s\tcpu_s\tpeak_rss_MB\tsummary")
    for ids in groups:
        first = None
        for _ in range(args.pairs):
            for tree, src in (("old", args.old_src), ("new", args.new_src)):
                r = _measure(src, _job(args, ids))
                label = "batch" if args.batch else ids[0]
                if "error" in r:
                    print(f"{label}\t{tree}\tFAILED: {r['error']}")
                    same = False
                    continue
                summ = r.get("summary")
                first = summ if first is None else first
                verdict = "-" if summ is None else ("same" if summ == first else "DIFFERS")
                same = same and verdict != "DIFFERS"
                print(f"{label}\t{tree}\t{r['wall_s']:.2f}\t{r['cpu_s']:.2f}\t{r['peak_rss_mb']:.0f}\t{verdict}",
                      flush=True)
    return 0 if same else 1


if __name__ == "__main__":
    raise SystemExit(main())
