"""Calibration from the image against the generator's known camera (roll, corner, lens)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from heaparchive.measure.calibration import estimate_k1, find_calibration
from heaparchive.measure.calibration_choice import choose_calibration
from heaparchive.measure.geometry import CellGeometry
from heaparchive.measure.rectify import CameraModel, build_rectifier
from heaparchive.synth import iter_frames, simulate
from heaparchive.synth.scene import SceneParams


def _empty_frame(**kw):
    p = SceneParams(t0_video_s=1.0, duration_s=1.5, codec="mjpeg", **kw)
    truth = simulate(p)
    frame = next(iter(iter_frames(p)))[1]
    return frame, truth["camera"], p


def _found(frame, cam, p):
    return find_calibration(frame, px_per_cm=cam["px_per_cm"], floor_row_px=cam["floor_row_px"],
                            wall_col_px=cam["wall_col_px"], closed_wall=p.closed_wall, length_cm=p.length_cm)


CASES = [dict(), dict(polarity="dark"), dict(closed_wall="right"), dict(width_px=480, height_px=360, px_per_cm=12.0),
         dict(width_px=480, height_px=360, px_per_cm=12.0, polarity="dark", closed_wall="right")]


@pytest.mark.parametrize("roll", [0.0, 1.5, -2.0, 3.0, -3.0])
@pytest.mark.parametrize("kw", CASES, ids=["bright", "dark", "right", "12ppc", "12ppc-dark-right"])
def test_roll_and_corner_are_found(kw, roll):
    frame, cam, p = _empty_frame(roll_deg=roll, **kw)
    c = _found(frame, cam, p)
    assert c is not None
    assert abs(c.roll_deg - roll) < 0.05, c.to_dict()
    # the corner: the metadata's integers are where the picture shows it (a rotation about it)
    assert abs(c.floor_row_px - cam["floor_row_px"]) < 0.5, c.to_dict()
    assert abs(c.wall_col_px - cam["wall_col_px"]) < 0.5, c.to_dict()
    assert c.residual_px < 0.5
    assert abs(c.floor_bow_px) < 0.5
    if c.px_per_cm is not None:  # the open end is in view in these frames
        assert abs(c.px_per_cm / cam["px_per_cm"] - 1) < 0.01


def test_a_corner_measured_off_by_pixels_is_seen():
    frame, cam, p = _empty_frame(roll_deg=0.0)
    c = find_calibration(frame, px_per_cm=cam["px_per_cm"], floor_row_px=cam["floor_row_px"] - 4,
                         wall_col_px=cam["wall_col_px"] + 3, closed_wall=p.closed_wall, length_cm=p.length_cm)
    assert c is not None and abs(c.floor_row_px - cam["floor_row_px"]) < 0.5
    choice = choose_calibration({"floor_row_px": cam["floor_row_px"] - 4, "wall_col_px": cam["wall_col_px"] + 3,
                                 "px_per_cm": cam["px_per_cm"]}, p.closed_wall, c)
    assert choice.used == "image" and choice.rectify
    assert choice.disagreement_px == pytest.approx(5.0, abs=0.5)


def test_a_featureless_picture_is_not_calibrated():
    rng = np.random.default_rng(0)
    noise = rng.normal(100, 5, (240, 320)).astype(np.float32)
    assert find_calibration(noise, px_per_cm=10, floor_row_px=200, wall_col_px=20, length_cm=28) is None


def test_a_level_camera_that_agrees_is_not_resampled():
    frame, cam, p = _empty_frame()
    choice = choose_calibration(cam, p.closed_wall, _found(frame, cam, p))
    assert not choice.rectify and choice.disagreement_px < 0.5


def test_a_stated_roll_that_disagrees_is_reported():
    frame, cam, p = _empty_frame(roll_deg=1.0)
    choice = choose_calibration({**cam, "roll_deg": 0.0}, p.closed_wall, _found(frame, cam, p))
    assert choice.used == "image" and choice.rectify
    assert choice.disagreement_deg == pytest.approx(1.0, abs=0.05)


@pytest.mark.parametrize("kw", [dict(), dict(closed_wall="right")], ids=["left", "right"])
def test_the_rectified_frame_is_the_level_frame(kw):
    """Roll a picture, rectify it with the roll found: the cell ROI matches the level picture's."""
    level, cam, p = _empty_frame(**kw)
    rolled, _, _ = _empty_frame(roll_deg=2.5, **kw)
    c = _found(rolled, cam, p)
    g = CellGeometry(cam["px_per_cm"], cam["floor_row_px"], cam["wall_col_px"], p.closed_wall, p.length_cm)
    choice = choose_calibration(cam, p.closed_wall, c)
    rect, g_out = build_rectifier(g, level.shape, corner_xy=choice.corner_xy, roll_deg=choice.roll_deg)
    r0, r1, c0, c1 = rect.crop
    out = rect(rolled[r0:r1, c0:c1]).astype(float)
    ref = g.orient(level).astype(float)
    ref = ref[..., ::-1] if p.closed_wall == "right" else ref  # orient mirrors; the rectifier keeps image order
    assert out.shape == ref.shape
    # compare away from the picture's border (filled by replication) and the thin wall line
    inner = (slice(10, -4), slice(6, -10)) if p.closed_wall == "left" else (slice(10, -4), slice(10, -6))
    diff = np.abs(out[inner] - ref[inner])
    assert np.median(diff) < 3.0
    # the floor's top edge in the rectified frame is at the metadata's row, level
    assert g_out.floor_row_px == ref.shape[0]


def test_lens_distortion_bows_the_floor_and_k1_is_estimated():
    frame, cam, p = _empty_frame(k1=-0.15)
    c = _found(frame, cam, p)
    assert c is not None
    assert abs(c.floor_bow_px) > 1.0  # barrel distortion bows the floor visibly
    model = cam["model"]
    f = model["matrix"][0][0]
    # the edge points of the floor and wall: k1 from their straightness
    cols = np.arange(cam["wall_col_px"] + 10, cam["wall_col_px"] + 500, 4, dtype=float) + 0.5
    floor_pts = np.stack([cols, c.floor.curve_at(cols)], axis=1)
    k1 = estimate_k1([floor_pts], frame.shape)
    assert k1 is not None and k1 < -0.03  # the right sign and size class (one line constrains it weakly)
    assert f == max(frame.shape)


def test_a_camera_model_undoes_the_lens():
    frame, cam, p = _empty_frame(k1=-0.15)
    model = CameraModel.from_metadata(cam["model"])
    from heaparchive.measure.rectify import undistort
    und = undistort(frame, model)
    # the corner the metadata gives is the distorted one; undistorted, the floor is straight
    c = find_calibration(und, px_per_cm=cam["px_per_cm"], floor_row_px=round(c_row(cam, model)),
                         wall_col_px=round(c_col(cam, model)), closed_wall=p.closed_wall, length_cm=p.length_cm)
    assert c is not None
    assert abs(c.floor_bow_px) < 0.5
    assert abs(c.roll_deg) < 0.05


def _undistorted_corner(cam, model):
    import cv2
    pt = np.array([[[cam["wall_col_px"] - 0.5 + 0.5, cam["floor_row_px"] - 0.5]]], np.float64)
    und = cv2.undistortPoints(pt, model.matrix, model.dist, P=model.matrix).reshape(2)
    return und[0] + 0.5, und[1] + 0.5


def c_row(cam, model):
    return _undistorted_corner(cam, model)[1]


def c_col(cam, model):
    return _undistorted_corner(cam, model)[0]


def test_calibration_time_is_reasonable_shape():
    frame, cam, p = _empty_frame()
    c = _found(frame, cam, p)
    d = c.to_dict()
    assert set(["floor_row_px", "wall_col_px", "roll_deg", "residual_px"]) <= set(d)
    assert all(isinstance(d[k], float) for k in ("floor_row_px", "wall_col_px", "roll_deg", "residual_px"))
    assert math.isfinite(d["roll_stderr_deg"])
