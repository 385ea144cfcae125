"""The catalog benchmark (docs/benchmarks.md, "Catalog and start-up").

    PYTHONPATH=src python scripts/bench_catalog.py OUT [--runs 1000,10000] [--repeat 5] [--keep]

Builds one archive growing to each size in turn (heaparchive.bench.catalog.make_archive),
times `runs`, `show`, `compare` and `reprocess --dry-run` on it after each size in fresh
processes, and `heaparchive --help` once; writes OUT/catalog.json and prints a table.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import sys
from pathlib import Path

from heaparchive.bench import catalog as cb


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out", type=Path)
    ap.add_argument("--runs", default="1000,10000", help="Comma-separated archive sizes, ascending.")
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--batch", type=int, default=500, help="Runs per commit while the archive is made.")
    ap.add_argument("--keep", action="store_true", help="Keep the archive and the frames.")
    args = ap.parse_args(argv)
    sizes = sorted(int(s) for s in args.runs.split(","))
    out = args.out
    work = out / "work"
    if work.exists():
        shutil.rmtree(work)
    work.mkdir(parents=True)

    def log(m: str) -> None:
        print(m, file=sys.stderr, flush=True)

    template = cb.template_run(work, log)
    archive = work / "archive"
    doc = {"load_before": os.getloadavg(), "sizes": []}
    start = 0
    for n in sizes:
        made = cb.make_archive(archive, n, work, template, start=start, batch=args.batch, log=log)
        start = n
        times = cb.time_commands(archive, "cat-00000", repeat=args.repeat,
                                 extra={"--help": ["--help"]} if n == sizes[0] else None)
        doc["sizes"].append({**made, "archive_mb": round(_size_mb(archive), 1), "times": times,
                             "load": os.getloadavg()})
        log(json.dumps(doc["sizes"][-1]))
    (out / "catalog.json").write_text(json.dumps(doc, indent=2))
    print(format_table(doc))
    if not args.keep:
        shutil.rmtree(work)
    return 0


def _size_mb(p: Path) -> float:
    return sum(f.stat().st_size for f in p.rglob("*") if f.is_file()) / 1e6


def format_table(doc: dict) -> str:
    lines = ["runs    command               wall s (median)  wall s (min)  CPU s (median)"]
    for s in doc["sizes"]:
        for name, t in s["times"].items():
            lines.append(f"{s['runs']:<7} {name:<21} {t['wall_s']:>15.3f}  {t['wall_min_s']:>12.3f}  {t['cpu_s']:>14.3f}")
    return "\n".join(lines)


if __name__ == "__main__":
    raise SystemExit(main())
