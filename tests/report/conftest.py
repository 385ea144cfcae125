"""A small processed archive for the report tests, built once per session:

    fixed-h05     fixed h, F 3 cm2/s, h 0.5 cm, 12 s: intermittent, self-checks pass
    fixed-h1      fixed h, F 3 cm2/s, h 1.0 cm, 10 s: continuous (X_c only a lower bound)
    variable-h06  variable h, F 3 cm2/s, h0 6 cm, 10 s, px_per_cm 5 % off in its metadata: intermittent, suspect (scale)
    raw-only      ingested, not processed
320x240 MJPEG synthetic scenes at 20 fps (heaparchive.synth: the truth is known).
"""

from __future__ import annotations

import json

import pytest

from heaparchive.operations.ingest import ingest
from heaparchive.pipeline.process import process
from heaparchive.pipeline.spec import load_spec
from heaparchive.synth import generate
from report_scenes import PROCESSED, SCENES, SMALL, write_scene


@pytest.fixture(scope="session")
def report_archive(tmp_path_factory):
    """(archive path, {run_id: truth summary})."""
    d = tmp_path_factory.mktemp("report-archive")
    truth = {}
    for rid, p in SCENES.items():
        res = write_scene(generate, d / "scenes", rid, SMALL, p)
        ingest(d / "arch", res.video, res.meta, res.rig_log)
        truth[rid] = json.loads(res.truth.read_text())["summary"]
    reports = process(d / "arch", list(PROCESSED), load_spec("standard"))
    assert [r.status for r in reports] == ["processed"] * 3, [r.error for r in reports]
    return d / "arch", truth


@pytest.fixture(scope="session")
def built_report(report_archive, tmp_path_factory):
    """The report of the whole archive (tests must not modify it): (outdir, files)."""
    from heaparchive.archive.repo import Archive
    from heaparchive.report import build_report

    out = tmp_path_factory.mktemp("report") / "site"
    files = build_report(Archive.open(report_archive[0]).read(), out)
    return out, files
