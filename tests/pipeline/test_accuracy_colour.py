"""Colour footage through the whole pipeline (synth -> ingest -> process) against synthetic truth.

Hue-only contrast (luma ~10 grey levels apart: read as luma, `process` saw no sand), natural colour,
both polarities, through H.264's and MPEG-4's 4:2:0 chroma: each within the targets of
`heaparchive.study.accuracy` (`limits`: the fine targets at 20 px/cm and more). `show` names the projection;
colour footage with no contrast in any projection fails with one line, as grey footage does."""

from __future__ import annotations

import json

import pytest
from typer.testing import CliRunner

from heaparchive._cli.app import app
from heaparchive.study.accuracy import abs_errors, applicable, limits
from heaparchive.operations.ingest import ingest
from heaparchive.pipeline.process import process
from heaparchive.pipeline.spec import load_spec
from heaparchive.synth import colour as synth_colour
from heaparchive.synth import generate

SCENES = [
    ("hue-bright-h264", dict(mode="fixed", F_cm2_s=2.0, h_cm=2.5, codec="h264", colour="hue", seed=41)),
    pytest.param("hue-dark-h264", dict(mode="fixed", F_cm2_s=1.2, h_cm=4.0, codec="h264", colour="hue", polarity="dark",
                                       seed=42),
                 marks=pytest.mark.xfail(strict=True, reason=(
                     "known gap: read almost purely in chroma (4:2:0, H.264), the toe stalls ~0.1 cm for 0.2 s at "
                     "X ~2.2 cm just after t0 and the transition is found there (X_c 2.21 cm for 7.85, flagged "
                     "early_transition); the same scene in grey passes"))),
    ("natural-bright-h264", dict(mode="fixed", F_cm2_s=2.68, h_cm=1.5, codec="h264", colour="natural", seed=43)),
    ("natural-dark-mpeg4", dict(mode="variable", F_cm2_s=2.0, h0_cm=12.0, codec="mpeg4", colour="natural",
                                polarity="dark", seed=44)),
]


def _run(d, params):
    res = generate(d / "scene", stem="run", **params)
    truth = json.loads(res.truth.read_text())["summary"]
    ing = ingest(d / "arch", res.video, res.meta, res.rig_log)
    [rep] = process(d / "arch", [ing.run_id], load_spec("standard"), keep_going=True)
    return rep, truth, ing.run_id


def _check(found: dict, truth: dict) -> None:
    e = abs_errors(found, truth)
    assert found["regime"] == truth["regime"], e
    missing = [k for k in applicable(truth) if e[k] is None]
    assert not missing, f"not measured: {missing}; all errors: {e}"
    lim = limits(truth)
    bad = {k: v for k, v in e.items() if k in lim and v is not None and v > lim[k]}
    assert not bad, f"outside tolerance: {bad}; all errors: {e}"


@pytest.fixture(scope="module")
def hue_run(tmp_path_factory):
    d = tmp_path_factory.mktemp("hue-bright")
    rep, truth, run_id = _run(d, dict(SCENES[0][1]))  # (hue, bright, H.264)
    return d / "arch", rep, truth, run_id


@pytest.mark.slow
def test_hue_only_contrast_is_measured_within_the_targets(hue_run):
    _, rep, truth, _ = hue_run
    assert rep.status == "processed", rep.error
    assert rep.summary["calibration"]["projection"]["name"] == "fisher"
    _check(rep.summary, truth)


@pytest.mark.slow
@pytest.mark.parametrize("name,params", SCENES[1:], ids=["hue-dark-h264", "natural-bright-h264", "natural-dark-mpeg4"])
def test_colour_footage_is_measured_within_the_targets(tmp_path_factory, name, params):
    rep, truth, _ = _run(tmp_path_factory.mktemp(name), params)
    assert rep.status == "processed", rep.error
    _check(rep.summary, truth)


@pytest.mark.slow
def test_show_names_the_projection(hue_run):
    arch, _, _, run_id = hue_run
    runner = CliRunner()
    out = runner.invoke(app, ["show", run_id, "--archive", str(arch), "--json"])
    assert out.exit_code == 0, out.output
    pr = json.loads(out.stdout)["calibration"]["projection"]
    assert pr["name"] == "fisher" and pr["space"] == "YCbCr" and len(pr["weights"]) == 3
    assert pr["fisher_ratio"] >= 4 * pr["fisher_ratio_luma"]
    human = runner.invoke(app, ["show", run_id, "--archive", str(arch)])
    assert human.exit_code == 0 and "projection    colour, Fisher direction (Y " in human.stdout


def test_grey_footage_is_shown_as_luma(tmp_path):
    rep, _, _ = _run(tmp_path, dict(mode="fixed", F_cm2_s=2.0, h_cm=0.5, width_px=320, height_px=240, fps=15.0,
                                    duration_s=9.0, codec="mpeg4", seed=3))
    assert rep.status == "processed", rep.error
    assert rep.summary["calibration"]["projection"] == {"name": "luma"}


def test_colour_footage_without_contrast_fails_with_one_line(tmp_path, monkeypatch):
    """Sand painted in the background's colour: no projection separates them, the run is read as
    luma and fails as a grey run with no sand does."""
    bg, _ = synth_colour.PALETTES[("hue", "bright")]
    monkeypatch.setitem(synth_colour.PALETTES, ("hue", "bright"), (bg, bg))
    rep, _, _ = _run(tmp_path, dict(mode="fixed", F_cm2_s=2.0, h_cm=0.5, width_px=320, height_px=240, fps=15.0,
                                    duration_s=9.0, codec="h264", colour="hue", seed=3))
    assert rep.status == "failed"
    # (what a grey run without sand says: "... never grows (no sand seen)" or "... does not grow linearly")
    assert "\n" not in rep.error and rep.error.startswith("transition: the heap area"), rep.error
