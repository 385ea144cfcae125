"""`heaparchive bench`: run time against error over synthetic scenes.

    from heaparchive.bench import run_bench
    doc = run_bench("bench-out", quick_suite=True)     # writes bench.json, bench.txt, bench.png
    doc["results"][0]["wall_s"], doc["results"][0]["err"]["X_c_rel"]

Modules: `suite` (scenes, settings, the scene cache), `worker` (one
measurement in a fresh process: `python -m heaparchive.bench.worker JOB`),
`runner` (the interleaved scene x setting matrix, errors against truth from `heaparchive.study.accuracy`),
`report` (tables, the targets, the Pareto plot).
"""

from __future__ import annotations

from .runner import errors_against_truth, run_bench
from .suite import FULL_SCENES, SETTINGS, TINY_SCENES, TINY_SETTINGS, Scene, Setting, build_spec, scaling_scenes

__all__ = ["run_bench", "errors_against_truth", "FULL_SCENES", "TINY_SCENES", "SETTINGS", "TINY_SETTINGS",
           "Scene", "Setting", "build_spec", "scaling_scenes"]
