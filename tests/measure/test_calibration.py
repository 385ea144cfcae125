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


def _line(residual, bow, a=335.0, b=-0.0349):
    from heaparchive.measure.calibration import EdgeLine

    return EdgeLine(a=a, b=b, s_ref=29.0, b_stderr=1e-4, residual_px=residual, n_points=300, n_scanned=300,
                    bow_px=bow, span_px=300.0, contrast=10.0)


def _calibration(floor, wall, tilt):
    from heaparchive.measure.calibration import Calibration

    return Calibration(floor_row_px=335.06, wall_col_px=26.9, roll_deg=2.0, residual_px=max(floor.residual_px,
                       wall.residual_px), roll_stderr_deg=0.004, floor_bow_px=floor.bow_px, wall_bow_px=wall.bow_px,
                       wall_tilt_deg=tilt, open_end_col_px=None, px_per_cm=None, closed_wall="left", floor=floor,
                       wall=wall)


@pytest.mark.parametrize("wall,tilt", [(_line(1.6, 2.8), -0.62), (_line(0.3, 0.1), 0.8)],
                         ids=["wall-bent", "wall-tilted"])
def test_a_misread_wall_keeps_the_floors_roll_and_the_metadatas_wall(wall, tilt):
    cam = {"floor_row_px": 335, "wall_col_px": 29, "px_per_cm": 12.0}
    choice = choose_calibration(cam, "left", _calibration(_line(0.12, 0.001, a=334.99), wall, tilt))
    assert choice.used == "floor" and choice.rectify
    assert choice.roll_deg == 2.0 and choice.corner_xy == (29.0, 334.99)
    assert choice.to_dict()["used"] == "floor"


@pytest.mark.parametrize("floor", [_line(1.2, 0.1), _line(0.2, 1.5)], ids=["floor-rough", "floor-bowed"])
def test_a_misread_wall_and_an_unclean_floor_leave_the_metadata(floor):
    cam = {"floor_row_px": 335, "wall_col_px": 29, "px_per_cm": 12.0, "roll_deg": 0.5}
    choice = choose_calibration(cam, "left", _calibration(floor, _line(1.6, 2.8), -0.62))
    assert choice.used == "metadata" and choice.roll_deg == 0.5 and choice.corner_xy == (29.0, 335.0)


def test_low_resolution_rolled_mpeg4_finds_its_wall_beside_the_container(tmp_path):
    """480x360 at 12 px/cm, rolled 2 deg, MPEG-4: the container beside the wall bent the wall's points when
    the innermost edge was taken (residual 1.6 px, 0.6 deg off perpendicular); told on the profile across
    the wall (`wall_face`), the wall is straight, near the metadata's corner, and the image is used."""
    import json

    from heaparchive.camera import calibrate as cal_mod
    from heaparchive.inputs.video import probe, read_frames
    from heaparchive.synth import generate

    res = generate(tmp_path, stem="run", mode="fixed", width_px=480, height_px=360, px_per_cm=12.0, roll_deg=2.0,
                   F_cm2_s=2.0, h_cm=3.0, codec="mpeg4", seed=12, duration_s=3.0)
    meta = json.loads(res.meta.read_text())
    first = [f for _, f in read_frames(res.video, probe(res.video), 0, 9)]
    found = cal_mod.calibrate_frame(cal_mod.empty_cell_frame(first), meta)[0]
    assert found is not None and found.residual_px < 0.5 and abs(found.wall_tilt_deg) < 0.5
    choice = choose_calibration(meta["camera"], "left", found)
    assert choice.used == "image" and choice.evidence == "near the metadata" and not choice.unresolved
    assert abs(choice.roll_deg - 2.0) < 0.05
    assert abs(choice.corner_xy[0] - 29.0) < 0.5 and abs(choice.corner_xy[1] - 335.0) < 0.5


@pytest.mark.parametrize("wall_side", ["left", "right"])
def test_the_floor_alone_gives_the_images_corner_and_roll(wall_side):
    """The floor-only choice (the wall's points made unusable) lands where the whole image's does, on both
    sides: the floor's row is taken at the metadata's wall column in the oriented picture."""
    from dataclasses import replace

    frame, cam, p = _empty_frame(roll_deg=2.0, closed_wall=wall_side)
    c = _found(frame, cam, p)
    whole = choose_calibration(cam, p.closed_wall, c)
    bent = replace(c, residual_px=1.6, wall=replace(c.wall, residual_px=1.6, bow_px=2.8))
    alone = choose_calibration(cam, p.closed_wall, bent)
    assert whole.used == "image" and alone.used == "floor"
    assert alone.roll_deg == whole.roll_deg
    assert abs(alone.corner_xy[0] - whole.corner_xy[0]) < 0.5 and abs(alone.corner_xy[1] - whole.corner_xy[1]) < 0.05
