"""Rig logs checked against their run (inputs/rig_check.py), on the generator's rig logs (known to be right)
and on the mistakes a lab makes: a log cut short, another run's log, a log with the wrong feed."""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest

from heaparchive.errors import RigLogError
from heaparchive.inputs.rig_check import check_rig_log, cover_margin_s
from heaparchive.inputs.riglog import load_rig_log
from heaparchive.synth import generate

SMALL = dict(width_px=320, height_px=240, fps=15, codec="mjpeg", duration_s=8)


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """Three synthetic runs: fixed h = 1.0 cm, fixed h = 2.5 cm, variable h0 = 20 cm (each 8 s of video)."""
    base = tmp_path_factory.mktemp("rigs")
    out = {}
    for name, kw in (("h1", dict(h_cm=1.0)), ("h25", dict(h_cm=2.5)), ("var", dict(mode="variable", h0_cm=20.0))):
        r = generate(base / name, stem=name, seed=2, **SMALL, **kw)
        rig, _ = load_rig_log(r.rig_log)
        t_video = np.arange(int(round(SMALL["duration_s"] * SMALL["fps"]))) / SMALL["fps"]
        out[name] = (rig, json.loads(r.meta.read_text()), t_video, None)
    return out


def test_the_generators_logs_are_accepted(runs):
    for rig, meta, t_video, _ in runs.values():
        assert check_rig_log(rig, meta, t_video) == []


def test_a_log_covering_part_of_the_video_is_refused(runs):
    rig, meta, t_video, _ = runs["h1"]
    keep = rig.t_s <= 2.0
    short = replace(rig, t_s=rig.t_s[keep], container_cm=rig.container_cm[keep],
                    event=tuple(e for e, k in zip(rig.event, keep) if k))
    with pytest.raises(RigLogError, match=r"covers t = 0\.\.2 s but the video runs 0\.\.7\.93 s"):
        check_rig_log(short, meta, t_video)
    late = replace(rig, t_s=rig.t_s + 3.0)  # starts 3 s after the first frame
    with pytest.raises(RigLogError, match="is it this run's log"):
        check_rig_log(late, meta, t_video)


def test_a_gap_within_the_margin_is_accepted(runs):
    rig, meta, t_video, _ = runs["h1"]
    margin = cover_margin_s(float(t_video[-1] - t_video[0]))
    keep = rig.t_s <= t_video[-1] - 0.9 * margin
    cut = replace(rig, t_s=rig.t_s[keep], container_cm=rig.container_cm[keep],
                  event=tuple(e for e, k in zip(rig.event, keep) if k))
    assert check_rig_log(cut, meta, t_video) == []


def test_another_runs_log(runs):
    """The 2.5 cm run's log on the 1.0 cm run: loud warning (legal only with a heap already in the first
    frame); the 1.0 cm run's log on the 2.5 cm run: refused (the outlet below h)."""
    rig25, _, t_video, _ = runs["h25"]
    rig1, meta1, _, _ = runs["h1"]
    [warning] = check_rig_log(rig25, meta1, t_video)
    assert "above feed.h_cm = 1 cm" in warning and "another run" in warning
    with pytest.raises(RigLogError, match="below feed.h_cm = 2.5 cm"):
        check_rig_log(rig1, runs["h25"][1], t_video)


def test_container_above_the_cell_is_refused(runs):
    rig, meta, t_video, _ = runs["h1"]
    tall = replace(rig, container_cm=rig.container_cm + np.linspace(0, 40, len(rig)))
    with pytest.raises(RigLogError, match="above feed.h_cm \\+ the cell's height \\(1 \\+ 28 cm\\)"):
        check_rig_log(tall, meta, t_video)
    meta_tall = {**meta, "cell": {**meta["cell"], "height_cm": 60.0}}  # a taller cell allows it
    assert check_rig_log(tall, meta_tall, t_video) == []


def test_variable_feed_container_must_stay_at_h0(runs):
    rig, meta, t_video, _ = runs["var"]
    assert np.allclose(rig.container_cm, 20.0)
    with pytest.raises(RigLogError, match="differs from feed.h0_cm = 23.5 cm"):
        check_rig_log(rig, {**meta, "feed": {"mode": "variable", "h0_cm": 23.5}}, t_video)
    rig_h1 = runs["h1"][0]
    with pytest.raises(RigLogError, match="does not move"):
        check_rig_log(rig_h1, meta, t_video)
