"""Accuracy of the whole pipeline (synth -> ingest -> process) against synthetic truth.

The matrix covers both modes, several (F_in, h) pairs, both lighting
polarities, three codecs and two resolutions. Targets (`heaparchive.study.accuracy.TARGETS`):
X_c within 3 %, t_c within 0.5 s, theta_s within 0.75 deg, F_in within 2 %,
h_cm within 0.2 cm; the quick pipeline's (`QUICK_TARGETS`): X_c within 5 %, t_c within 1 s.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from heaparchive.study.accuracy import QUICK_TARGETS, TARGETS, abs_errors, applicable
from heaparchive.operations.ingest import ingest
from heaparchive.pipeline.process import process
from heaparchive.pipeline.spec import load_spec
from heaparchive.synth import generate

# (id, synth parameters)
FAST = [
    ("fixed-F2.68-h1.5-mjpeg-bright", dict(mode="fixed", F_cm2_s=2.68, h_cm=1.5, codec="mjpeg", polarity="bright", seed=11)),
    ("fixed-F1.2-h4-mpeg4-dark", dict(mode="fixed", F_cm2_s=1.2, h_cm=4.0, codec="mpeg4", polarity="dark", seed=12)),
    ("fixed-F2.0-h2.5-ffv1-bright", dict(mode="fixed", F_cm2_s=2.0, h_cm=2.5, codec="ffv1", polarity="bright", seed=13)),
    ("variable-F2.0-h0_12-mjpeg-dark", dict(mode="variable", F_cm2_s=2.0, h0_cm=12.0, codec="mjpeg", polarity="dark", seed=14)),
    ("variable-F1.5-h0_18-mpeg4-bright", dict(mode="variable", F_cm2_s=1.5, h0_cm=18.0, codec="mpeg4", polarity="bright", seed=15)),
    ("fixed-F2.68-h1.5-right-wall", dict(mode="fixed", F_cm2_s=2.68, h_cm=1.5, codec="mjpeg", closed_wall="right", seed=16)),
]
SLOW = [
    ("fixed-F2.68-h1.5-1024-mpeg4-dark", dict(mode="fixed", F_cm2_s=2.68, h_cm=1.5, codec="mpeg4", polarity="dark",
                                              width_px=1024, height_px=768, seed=21)),
    ("variable-F2.43-h0_23.5-1024-ffv1", dict(mode="variable", F_cm2_s=2.43, h0_cm=23.5, codec="ffv1",
                                              width_px=1024, height_px=768, seed=22)),
    ("fixed-F0.75-h8-1024-mjpeg-dark", dict(mode="fixed", F_cm2_s=0.75, h_cm=8.0, codec="mjpeg", polarity="dark",
                                            width_px=1024, height_px=768, seed=23)),
]


def run_scene(tmp_path_factory, name: str, params: dict) -> tuple[dict, dict]:
    d = tmp_path_factory.mktemp(name)
    res = generate(d / "scene", stem="run", **params)
    truth = json.loads(res.truth.read_text())["summary"]
    ing = ingest(d / "arch", res.video, res.meta, res.rig_log)
    [rep] = process(d / "arch", [ing.run_id], load_spec("standard"), keep_going=False)
    return rep.summary, truth


def check(found: dict, truth: dict) -> None:
    e = {"regime": (found["regime"], truth["regime"]), **abs_errors(found, truth)}
    assert found["regime"] == truth["regime"], e
    missing = [k for k in applicable(truth) if e[k] is None]
    assert not missing, f"not measured: {missing}; all errors: {e}"
    bad = {k: v for k, v in e.items() if k in TARGETS and v is not None and v > TARGETS[k]}
    assert not bad, f"outside tolerance: {bad}; all errors: {e}"


@pytest.mark.parametrize("name,params", FAST, ids=[n for n, _ in FAST])
def test_accuracy_fast(tmp_path_factory, name, params):
    check(*run_scene(tmp_path_factory, name, params))


@pytest.mark.slow
@pytest.mark.parametrize("name,params", SLOW, ids=[n for n, _ in SLOW])
def test_accuracy_full_size(tmp_path_factory, name, params):
    check(*run_scene(tmp_path_factory, name, params))


QUICK = [
    ("quick-fixed-mjpeg", dict(mode="fixed", F_cm2_s=2.68, h_cm=1.5, codec="mjpeg", seed=31)),
    ("quick-fixed-mpeg4-dark-late-t0", dict(mode="fixed", F_cm2_s=1.2, h_cm=4.0, codec="mpeg4", polarity="dark",
                                            t0_video_s=4.0, seed=32)),
    ("quick-variable-ffv1", dict(mode="variable", F_cm2_s=2.0, h0_cm=12.0, codec="ffv1", seed=33)),
    ("quick-fixed-hdf5-12bit", dict(mode="fixed", F_cm2_s=2.68, h_cm=1.5, codec="hdf5", bit_depth=12,
                                    width_px=320, height_px=240, seed=34)),
]


@pytest.mark.parametrize("name,params", QUICK, ids=[n for n, _ in QUICK])
def test_quick_pipeline_accuracy(tmp_path_factory, name, params):
    """The quick pipeline trades a known, small error: X_c within 5 %, t_c within 1 s."""
    d = tmp_path_factory.mktemp(name)
    res = generate(d / "scene", stem="run", **params)
    truth = json.loads(res.truth.read_text())["summary"]
    ing = ingest(d / "arch", res.video, res.meta, res.rig_log)
    [rep] = process(d / "arch", [ing.run_id], load_spec("quick"), keep_going=False)
    found = rep.summary
    assert found["regime"] == truth["regime"]
    e = abs_errors(found, truth)
    assert e["X_c_rel"] < QUICK_TARGETS["X_c_rel"] and e["t_c_s"] < QUICK_TARGETS["t_c_s"], e
    assert rep.frames_decoded > 0


def test_a_container_frozen_into_the_reference_does_not_bias_the_slope(tmp_path_factory):
    """Low container (h = 2 cm) resting over the wall when the reference frames
    are taken: its footprint is repaired out of the reference, outline included,
    so the near-wall surface and theta_s match the truth. (Before the smooth fill
    replaced gradient inpainting, a dark rim leaked into the footprint and theta_s
    came out 0.7 deg low.)"""
    found, truth = run_scene(tmp_path_factory, "container-footprint",
                             dict(mode="fixed", F_cm2_s=2.0, h_cm=2.0, codec="mpeg4", polarity="dark", seed=2))
    assert found["regime"] == "intermittent"
    assert abs(found["theta_s_deg"] - truth["theta_s_deg"]) < 0.25
    assert abs(found["X_c_cm"] / truth["X_c_cm"] - 1) < 0.01


# the heap reaches the open end in the intermittent regime and spills for 12 s more (issue 25 section 4)
SPILL = dict(length_cm=12.0, F_cm2_s=2.68, h_cm=1.0, spill_s=12.0, width_px=320, height_px=240, fps=15)


@pytest.mark.parametrize("codec,seed,stop", [("mjpeg", 5, True), ("h264", 6, True), ("mjpeg", 7, False)],
                         ids=["mjpeg-coarse-pass", "h264-streaming-stop", "mjpeg-every-frame"])
def test_a_run_spilling_past_the_open_end(tmp_path_factory, codec, seed, stop):
    """Past the open end the area no longer measures F_in and the apex (h) follows the spill: F_in and h come
    from the regime before it, within the fine targets (24 px/cm); the outlet is where the toe reaches the
    lip; no flag. With `stop_at_open_end` off every spilling frame is measured, and the analysis still ends
    at the outlet."""
    from dataclasses import replace

    from heaparchive.study.accuracy import limits, outside_targets

    d = tmp_path_factory.mktemp(f"spill-{codec}-{seed}")
    res = generate(d / "scene", stem="run", codec=codec, seed=seed, **SPILL)
    truth = json.loads(res.truth.read_text())["summary"]
    ppc = json.loads(res.meta.read_text())["camera"]["px_per_cm"]
    truth = {**truth, "px_per_cm": ppc}
    assert ppc >= 20 and limits(truth)["F_in_rel"] == 0.005 and limits(truth)["h_cm"] == 0.1
    spec = load_spec("standard")
    if not stop:
        spec = replace(spec, decode=replace(spec.decode, stop_at_open_end=False))
    ing = ingest(d / "arch", res.video, res.meta, res.rig_log)
    [rep] = process(d / "arch", [ing.run_id], spec, keep_going=False)
    found = rep.summary
    assert not outside_targets(found, truth), (outside_targets(found, truth), abs_errors(found, truth))
    # the outlet: where the toe reaches the lip, or a plateau within a pixel or two of it (seed 7: 0.04 cm short)
    series = json.loads(res.truth.read_text())["series"]
    k = int(np.searchsorted(series["t"], found["t_outlet_s"]))
    assert found["t_outlet_s"] <= truth["t_outlet_s"] + 0.3
    assert series["X"][k] >= SPILL["length_cm"] - 2.0 / ppc, (found["t_outlet_s"], truth["t_outlet_s"])
    assert found["n_avalanches"] == pytest.approx(truth["n_avalanches"], abs=1)
    assert found["quality"]["status"] == "ok", found["quality"]
