"""Accuracy against heaparchive.synth scenes (their truth.json), through a real
codec: X_c within 3 %, t_c within 0.5 s, theta_s within 0.75 deg, F_in within 2 %."""

import json

import numpy as np
import pytest
from synth_run import measure_run

from heaparchive import synth

SMALL = dict(width_px=320, height_px=240, fps=15)
SCENES = {
    "fixed-bright-mpeg4": dict(SMALL, codec="mpeg4"),
    "fixed-dark-mjpeg": dict(SMALL, codec="mjpeg", polarity="dark"),
    "variable-bright-ffv1": dict(SMALL, codec="ffv1", mode="variable", F_cm2_s=2.43, h0_cm=12.0),
    "fixed-dark-right-mpeg4": dict(SMALL, codec="mpeg4", polarity="dark", closed_wall="right", F_cm2_s=1.8),
    "late-start-drift-mjpeg": dict(SMALL, codec="mjpeg", t0_video_s=-1.5, light_drift=0.3, light_gradient=0.6),
    "open-end-continuous-mpeg4": dict(SMALL, codec="mpeg4", h_cm=12.0),
}
SLOW = {
    "fixed-bright-mpeg4-640": dict(width_px=640, height_px=480, fps=30, codec="mpeg4"),
    "variable-dark-mjpeg-640": dict(width_px=640, height_px=480, fps=30, codec="mjpeg", polarity="dark",
                                    mode="variable", F_cm2_s=0.75, h0_cm=23.5),
}


def _check(tmp_path, params):
    res = synth.generate(tmp_path, **params)
    truth = json.loads(res.truth.read_text())["summary"]
    t, series, r, bg = measure_run(res.video, res.meta)
    assert bg.polarity == (1 if params.get("polarity", "bright") == "bright" else -1)
    assert r.regime == truth["regime"]
    assert r.F_in_cm2_s == pytest.approx(truth["F_in_cm2_s"], rel=0.02)
    # t0 is an extrapolation to area = 0: looser when the video starts late
    assert r.t0_video_s == pytest.approx(truth["t0_video_s"], abs=0.1 if truth["t0_video_s"] >= 0 else 0.25)
    if truth["regime"] == "intermittent":
        assert r.X_c_cm == pytest.approx(truth["X_c_cm"], rel=0.03)
        assert r.t_c_s == pytest.approx(truth["t_c_s"], abs=0.5)
        assert r.theta_s_deg == pytest.approx(truth["theta_s_deg"], abs=0.75)
        assert abs(r.n_avalanches - truth["n_avalanches"]) <= max(1, 0.25 * truth["n_avalanches"])
    else:
        assert np.isnan(r.X_c_cm) and r.X_c_min_cm == pytest.approx(truth["X_c_min_cm"], rel=0.03)
        if truth["t_open_s"] is not None:
            assert r.t_open_s == pytest.approx(truth["t_open_s"], abs=0.5)
    d = r.to_dict()
    json.dumps(d, allow_nan=False)
    return r, truth


@pytest.mark.parametrize("name", list(SCENES))
def test_synth_scene(tmp_path, name):
    _check(tmp_path, SCENES[name])


@pytest.mark.slow
@pytest.mark.parametrize("name", list(SLOW))
def test_synth_scene_640(tmp_path, name):
    _check(tmp_path, SLOW[name])
