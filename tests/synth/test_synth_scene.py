"""SceneParams: defaults, round trips, and refusals that name the parameter."""

from __future__ import annotations

import json

import pytest

from heaparchive.errors import InputError
from heaparchive.synth import SceneParams, generate
from heaparchive.synth.scene import RUN_ID_PATTERN


def test_defaults_are_the_papers_example():
    p = SceneParams()
    assert (p.mode, p.F_cm2_s, p.h_cm, p.h0_cm, p.P_s_cm1_5, p.theta_s_deg) == (
        "fixed", 2.68, 1.5, 23.5, 3.27, 33.5)
    assert (p.width_px, p.height_px, p.fps, p.t0_video_s) == (640, 480, 30.0, 1.0)
    assert (p.codec, p.extension, p.polarity, p.closed_wall) == ("mpeg4", "mp4", "bright", "left")
    assert p.show_jet and p.show_container and p.stop_at_open_end
    assert p.laser_offset == pytest.approx(1.35)


def test_round_trip_through_json():
    p = SceneParams(mode="variable", F_cm2_s=1.2, h0_cm=25, codec="png", seed=7,
                    polarity="dark", closed_wall="right", duration_s=12)
    q = SceneParams.from_dict(json.loads(json.dumps(p.to_dict())))
    assert q == p
    assert q.to_dict() == p.to_dict()
    assert isinstance(q.h0_cm, float)  # ints are normalised


def test_replace_validates():
    p = SceneParams()
    assert p.replace(seed=4).seed == 4
    with pytest.raises(InputError, match="fps"):
        p.replace(fps=0)


@pytest.mark.parametrize(
    ("changes", "key"),
    [
        ({"mode": "constant"}, "mode"),
        ({"F_cm2_s": -1.0}, "F_cm2_s"),
        ({"F_cm2_s": float("nan")}, "F_cm2_s"),
        ({"F_cm2_s": True}, "F_cm2_s"),
        ({"F_cm2_s": "2.68"}, "F_cm2_s"),
        ({"h_cm": 0}, "h_cm"),
        ({"h_cm": 100}, "h_cm"),
        ({"width_px": 641}, "width_px"),
        ({"height_px": 32}, "height_px"),
        ({"codec": "h265"}, "codec"),
        ({"codec": "mjpeg", "video_ext": "mp4"}, "video_ext"),
        ({"codec": "png", "video_ext": "avi"}, "video_ext"),
        ({"polarity": "grey"}, "polarity"),
        ({"closed_wall": "top"}, "closed_wall"),
        ({"drop_frames": 0.9}, "drop_frames"),
        ({"seed": -1}, "seed"),
        ({"seed": 1.5}, "seed"),
        ({"run_id": "bad id!"}, "run_id"),
        ({"date": "14/03/2026"}, "date"),
        ({"show_jet": 1}, "show_jet"),
        ({"duration_s": 5.0, "t0_video_s": 6.0}, "t0_video_s"),
        ({"duration_s": 1e6}, "duration_s"),
        ({"motor_step_cm": 3.0}, "motor_step_cm"),
        ({"mode": "variable", "h0_cm": 0.5}, "h0_cm"),
    ],
)
def test_bad_values_are_refused_naming_the_key(changes, key):
    with pytest.raises(InputError, match=rf"SceneParams\.{key}: expected .* Got .* instead"):
        SceneParams(**changes)


def test_errors_are_value_errors():
    with pytest.raises(ValueError):
        SceneParams(noise=-1)


def test_unknown_keys_are_refused():
    with pytest.raises(InputError, match="unknown parameter.*'tint'"):
        SceneParams.from_dict({"tint": "red"})
    with pytest.raises(InputError, match="SceneParams.colour: expected one of 'none', 'natural', 'hue'"):
        SceneParams.from_dict({"colour": "red"})
    with pytest.raises(InputError, match="unknown parameter.*'bogus'"):
        generate("/nonexistent-never-created", bogus=1)


def test_low_variable_container_is_allowed():
    SceneParams(mode="variable", h0_cm=10.0)  # the feed chokes before the open end


def test_run_id_derived_from_params():
    assert SceneParams().derived_run_id == "synth-fixed-F2.68-h1.5-s0"
    assert SceneParams(mode="variable", seed=2).derived_run_id == "synth-variable-F2.68-h0_23.5-s2"
    a = SceneParams(polarity="dark").derived_run_id
    b = SceneParams(codec="ffv1").derived_run_id
    assert a.startswith("synth-fixed-F2.68-h1.5-s0-") and a != b
    assert SceneParams(run_id="mine-1").derived_run_id == "mine-1"
    for rid in (a, b, SceneParams(F_cm2_s=0.4213, h_cm=12.25, seed=123456).derived_run_id):
        assert RUN_ID_PATTERN.match(rid)
