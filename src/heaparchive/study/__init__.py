"""Validation studies: accuracy against the truth of synthetic scenes on degraded video.

Modules: `runner` (one scene synthesised, ingested, processed and compared
with its truth; the study tables' error keys and targets from
`heaparchive.study.accuracy`), `stress` (one stress parameter at a time),
`spotcheck` (single scenes unlike the synth defaults), `camera_effects`
(camera effects applied to lossless scenes). On the command line:
``heaparchive study stress|spotcheck|camera-effects OUTDIR``; the results are
in docs/stress.md. `intervals` is apart: a Monte Carlo of the paper's model
with no video, through `compare` (``heaparchive study intervals``,
docs/definitions.md).
"""

from __future__ import annotations

from .._lazy import lazy_attributes

#: imported on first use, so that `heaparchive.study.accuracy` (the targets, used by bench/ and
#: the tests) does not import the runner (the pipeline, the synthetic scenes)
_WHERE = {"ERROR_KEYS": "runner", "TARGETS": "runner", "run_case": "runner", "scene_errors": "runner"}

__all__ = ["ERROR_KEYS", "TARGETS", "run_case", "scene_errors"]

__getattr__ = lazy_attributes(__name__, _WHERE, globals())
