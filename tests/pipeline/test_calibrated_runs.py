"""A rolled camera end to end: found from the image, measured in the cell's frame, within the targets;
and what a run carries downstream: stderrs, quality, calibration, and compare leaving suspect runs out."""

from __future__ import annotations

import json

import pytest
from typer.testing import CliRunner

from heaparchive._cli.app import app
from heaparchive.study.accuracy import TARGETS
from heaparchive.operations.ingest import ingest
from heaparchive.pipeline.process import process
from heaparchive.pipeline.spec import load_spec
from heaparchive.archive.query import leave_out_suspect
from heaparchive.synth import generate

SCENE = dict(mode="fixed", F_cm2_s=3.0, h_cm=0.5, codec="mjpeg", width_px=480, height_px=360, duration_s=12.0,
             seed=41)


@pytest.fixture(scope="module")
def rolled(tmp_path_factory):
    d = tmp_path_factory.mktemp("rolled")
    out = {}
    for roll in (0.0, 2.5, -3.0):
        res = generate(d / f"s{roll}", stem="run", roll_deg=roll, **SCENE)
        ing = ingest(d / "arch", res.video, res.meta, res.rig_log)
        [rep] = process(d / "arch", [ing.run_id], load_spec("standard"), keep_going=False)
        out[roll] = (rep.summary, json.loads(res.truth.read_text())["summary"], ing.run_id)
    return d / "arch", out


@pytest.mark.parametrize("roll", [2.5, -3.0])
def test_a_rolled_camera_is_measured_within_the_targets(rolled, roll):
    _, out = rolled
    found, truth, _ = out[roll]
    cal = found["calibration"]
    assert cal["rectified"] and abs(cal["roll_deg"] - roll) < 0.05
    assert abs(found["X_c_cm"] / truth["X_c_cm"] - 1) <= TARGETS["X_c_rel"]
    assert abs(found["t_c_s"] - truth["t_c_s"]) <= max(TARGETS["t_c_s"], 0.02 * truth["t_c_s"])
    assert abs(found["theta_s_deg"] - truth["theta_s_deg"]) <= TARGETS["theta_s_deg"]
    assert abs(found["F_in_cm2_s"] / truth["F_in_cm2_s"] - 1) <= TARGETS["F_in_rel"]
    assert abs(found["h_cm"] - truth["h_cm"]) <= TARGETS["h_cm"]


def test_a_level_camera_is_not_resampled(rolled):
    _, out = rolled
    found, _, _ = out[0.0]
    assert found["calibration"]["used"] == "image" and not found["calibration"]["rectified"]


def test_show_carries_stderrs_quality_and_calibration(rolled):
    arch, out = rolled
    rid = out[2.5][2]
    res = CliRunner().invoke(app, ["show", rid, "--archive", str(arch), "--json"])
    assert res.exit_code == 0, res.output
    d = json.loads(res.output)
    for k in ("X_c_cm", "t_c_s", "theta_s_deg", "F_in_cm2_s", "h_cm"):
        assert d[f"{k}_stderr"] is not None and d[f"{k}_stderr"] > 0
    assert d["quality"]["status"] in ("ok", "suspect")
    assert set(d["calibration"]) >= {"given", "found", "used", "residual_px"}
    res = CliRunner().invoke(app, ["runs", "--archive", str(arch), "--where", 'quality == "ok"', "--json"])
    assert res.exit_code == 0, res.output
    assert all(r["quality"] == "ok" for r in json.loads(res.output))


def test_compare_leaves_suspect_runs_out_and_says_so():
    rows = [{"run_id": "a", "quality": "ok"}, {"run_id": "b", "quality": "suspect", "quality_flags": ["h_vs_feed"]},
            {"run_id": "c", "quality": None}]
    kept, out = leave_out_suspect(rows)
    assert [r["run_id"] for r in kept] == ["a", "c"]
    assert out == [{"run_id": "b", "flags": ["h_vs_feed"]}]
    kept, out = leave_out_suspect(rows, include_suspect=True)
    assert len(kept) == 3 and out == []
