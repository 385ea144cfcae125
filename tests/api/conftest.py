"""A small archive made through the API itself, once per session (about 25 s):

    fixed-a      fixed h, F 3 cm2/s, h 0.5 cm, 12 s: intermittent
    fixed-b      fixed h, F 3 cm2/s, h 0.8 cm, 12 s: intermittent
    variable-c   variable h, F 3 cm2/s, h0 6 cm, 10 s: intermittent, predicted by compare
320x240 MJPEG synthetic scenes at 20 fps (heaparchive.synth). Tagged `v1` once all three are processed.
Tests must not modify it: writing tests make their own archive.
"""

from __future__ import annotations

import pytest

import heaparchive as ha
from heaparchive.synth import generate

SMALL = dict(width_px=320, height_px=240, fps=20, codec="mjpeg")
SCENES = {
    "fixed-a": dict(mode="fixed", F_cm2_s=3.0, h_cm=0.5, duration_s=12, seed=1),
    "fixed-b": dict(mode="fixed", F_cm2_s=3.0, h_cm=0.8, duration_s=12, seed=2),
    "variable-c": dict(mode="variable", F_cm2_s=3.0, h0_cm=6.0, duration_s=10, seed=3),
}


@pytest.fixture(scope="session")
def api_archive(tmp_path_factory):
    """The archive's folder."""
    d = tmp_path_factory.mktemp("api-archive")
    arch = ha.open_archive(d / "arch", mode="w")
    for rid, p in SCENES.items():
        res = generate(d / "scenes", stem=rid, run_id=rid, **SMALL, **p)
        assert arch.ingest(res.video, res.meta, res.rig_log).status == "ingested"
    reports = arch.process()
    assert [r.status for r in reports] == ["processed"] * 3, [r.error for r in reports]
    arch.tag("v1")
    return d / "arch"
