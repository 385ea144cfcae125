"""A camera turned 4 deg about a vertical axis, end to end against synth's truth: measured through the
metadata's control points or a checkerboard's mapping (`calibrate --board --write`), within the targets;
flagged without a mapping; a level camera with the same ruler neither flagged nor resampled."""

from __future__ import annotations

import json

import cv2
import numpy as np
import pytest
from typer.testing import CliRunner

from heaparchive._cli.app import app
from heaparchive.study.accuracy import limits, outside_targets
from heaparchive.operations.ingest import ingest
from heaparchive.pipeline.process import process
from heaparchive.pipeline.spec import load_spec
from heaparchive.synth import SceneParams, generate
from heaparchive.synth.render import Layout
from helpers import one_error_line

pytestmark = pytest.mark.slow

SCENE = dict(mode="fixed", F_cm2_s=3.0, h_cm=0.5, codec="mjpeg", width_px=480, height_px=360, duration_s=12.0,
             px_per_cm=14.0, ticks="floor", seed=41)
#: the issue's targets at a 4 deg turn with the mapping
PERSPECTIVE_TARGETS = {"X_c_rel": 0.01, "F_in_rel": 0.01}

runner = CliRunner()


def _run(tmp, name, **kw):
    res = generate(tmp / name, stem="run", **SCENE, **kw)
    arch = tmp / f"arch-{name}"
    ing = ingest(arch, res.video, res.meta, res.rig_log)
    [rep] = process(arch, [ing.run_id], load_spec("standard"), keep_going=False)
    return rep.summary, json.loads(res.truth.read_text())["summary"], res


def _board(tmp, p: SceneParams):
    """A picture of a 10x7 checkerboard (1.5 cm squares) flat on the glass, seen by the scene's camera."""
    from measure.test_perspective import _board_picture

    path = tmp / "board.png"
    cv2.imwrite(str(path), _board_picture(p, Layout.for_params(p)))
    return path


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("perspective")
    out = {"mapped": _run(tmp, "mapped", turn_deg=4.0, control_points_in_meta=True),
           "unmapped": _run(tmp, "unmapped", turn_deg=4.0),
           "level": _run(tmp, "level")}
    # the lab's way: the run without a mapping, calibrated from a board picture, then processed
    res = out["unmapped"][2]
    board = _board(tmp, SceneParams(**SCENE, turn_deg=4.0))
    cal = runner.invoke(app, ["calibrate", str(res.video), "--meta", str(res.meta), "--board", str(board),
                              "--board-squares", "10x7", "--square-cm", "1.5", "--write", "--json"])
    assert cal.exit_code == 0, cal.output
    out["board_cli"] = json.loads(cal.stdout)
    arch = tmp / "arch-board"
    ing = ingest(arch, res.video, res.meta, res.rig_log)
    [rep] = process(arch, [ing.run_id], load_spec("standard"), keep_going=False)
    out["board"] = (rep.summary, out["unmapped"][1], res)
    return out


def _flags(summary):
    return {f["name"]: f["message"] for f in summary["quality"]["flags"]}


@pytest.mark.parametrize("how", ["mapped", "board"])
def test_a_turned_camera_with_its_mapping_is_within_the_targets(runs, how):
    found, truth, _ = runs[how]
    assert found["calibration"]["used"] == "mapping" and found["calibration"]["rectified"]
    assert outside_targets(found, truth) == {}
    lim = {**limits(truth), **PERSPECTIVE_TARGETS}
    assert abs(found["X_c_cm"] / truth["X_c_cm"] - 1) <= lim["X_c_rel"]
    assert abs(found["F_in_cm2_s"] / truth["F_in_cm2_s"] - 1) <= lim["F_in_rel"]
    assert "perspective" not in _flags(found)


def test_the_board_calibration_writes_the_mapping(runs):
    d = runs["board_cli"]
    assert d["board"]["n_corners"] == 54 and d["board"]["rms_px"] < 0.25
    meta = json.loads(runs["board"][2].meta.read_text())
    assert np.asarray(meta["camera"]["homography"]).shape == (3, 3)
    assert runs["board"][0]["calibration"]["mapping"]["source"] == "camera.homography"


def test_a_turned_camera_without_a_mapping_is_flagged_with_how_to_calibrate(runs):
    found, truth, _ = runs["unmapped"]
    msg = _flags(found).get("perspective")
    assert msg is not None and "not square to the glass" in msg and "calibrate" in msg and "--board" in msg
    assert found["quality"]["status"] == "suspect"


def test_a_level_camera_with_a_ruler_is_not_flagged(runs):
    found, truth, _ = runs["level"]
    c = found["calibration"]
    assert c["perspective"]["status"] == "none seen" and "perspective" not in _flags(found)
    assert c["used"] != "mapping" and "mapping" not in c
    assert outside_targets(found, truth) == {}


def test_ingest_refuses_a_bad_mapping_with_one_line(tmp_path, runs):
    res = runs["mapped"][2]
    meta = json.loads(res.meta.read_text())
    meta["camera"]["control_points"] = meta["camera"]["control_points"][:3]
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(meta))
    arch = tmp_path / "arch"
    out = runner.invoke(app, ["ingest", str(res.video), "--meta", str(bad), "--rig-log", str(res.rig_log),
                              "--archive", str(arch)])
    one_error_line(out, "camera.control_points")
    assert not (arch / "repo").exists() or not any(arch.iterdir())
