"""A camera not square to the glass: the metadata's mapping validated, the frames resampled through it, the
checkerboard calibration, and the ruler's sign of perspective (synth's turned camera as the truth)."""

from __future__ import annotations

import copy
import math

import cv2
import numpy as np
import pytest

from heaparchive.camera.calibrate import calibrate_frame
from heaparchive.errors import MetadataError
from heaparchive.inputs.metadata import validate_metadata
from heaparchive.measure.board import board_mapping
from heaparchive.measure.calibration_choice import choose_calibration
from heaparchive.measure.geometry import CellGeometry
from heaparchive.measure.perspective import apply_homography, cell_mapping
from heaparchive.measure.rectify import build_rectifier
from heaparchive.synth import SceneParams, iter_frames
from heaparchive.synth.camera import control_points, measured_camera, true_mapping
from heaparchive.synth.meta import metadata_dict
from heaparchive.synth.render import Layout

SCENE = dict(width_px=480, height_px=360, px_per_cm=14.0, duration_s=3.0, ticks="floor", codec="ffv1")


def _scene(**kw):
    p = SceneParams(**{**SCENE, **kw})
    lay = Layout.for_params(p)
    return p, lay, metadata_dict(p, lay, truth_name="t.json")


def test_the_control_points_give_the_true_mapping():
    p, lay, meta = _scene(turn_deg=4.0, control_points_in_meta=True)
    m = cell_mapping(validate_metadata(meta))
    assert m is not None and m.source == "control_points" and m.rms_px < 0.1
    H = true_mapping(p, lay)
    cm = np.array([[x, y] for x in (0, 7, 14, 21, 28) for y in (0, 5, 10)], float)
    px_true = apply_homography(np.linalg.inv(H), cm)
    assert np.max(np.abs(apply_homography(m.H, px_true) - cm)) < 0.01  # cm: the points are read to 0.1 px


def _bad(meta, **camera):
    m = copy.deepcopy(meta)
    for k, v in camera.items():
        if v is ...:
            m["camera"].pop(k, None)
        else:
            m["camera"][k] = v
    with pytest.raises(MetadataError) as e:
        validate_metadata(m)
    msg = str(e.value)
    assert "\n" not in msg
    return msg


def test_bad_mappings_are_refused_with_one_line_naming_the_key():
    p, lay, meta = _scene(turn_deg=4.0, control_points_in_meta=True)
    cps = meta["camera"]["control_points"]
    assert "camera.control_points" in _bad(meta, control_points=cps[:3]) and "at least 4" in _bad(
        meta, control_points=cps[:3])
    on_a_line = [{"px": [20.0 + 14 * k, 340.0], "cm": [float(k), 0.0]} for k in range(6)]
    assert "degenerate" in _bad(meta, control_points=on_a_line)
    # a fifth point (where the true mapping puts it), then one of the five mistyped by 30 px
    H = true_mapping(p, lay)
    mid = apply_homography(np.linalg.inv(H), [[14.0, 7.0]])[0]
    five = copy.deepcopy(cps) + [{"px": [float(mid[0]), float(mid[1])], "cm": [14.0, 7.0]}]
    assert cell_mapping({**meta, "camera": {**meta["camera"], "control_points": five}}).rms_px < 0.1
    five[1]["px"][0] += 30.0
    assert "do not fit a plane mapping" in _bad(meta, control_points=five)
    assert "from camera.wall_col_px / camera.floor_row_px" in _bad(meta, wall_col_px=meta["camera"]["wall_col_px"] + 20)
    assert "cm or mm" in _bad(meta, control_points=..., homography=(np.diag([10, 10, 1.0]) @ H).tolist())
    assert "not both" in _bad(meta, homography=H.tolist())
    assert "camera.homography" in _bad(meta, control_points=..., homography=[[1, 0], [0, 1]])
    flipped = [{"px": c["px"], "cm": [28.0 - c["cm"][0], c["cm"][1]]} for c in cps]
    assert "camera.control_points" in _bad(meta, control_points=flipped)
    assert cell_mapping(validate_metadata(copy.deepcopy(meta))) is not None


def test_the_rectifier_resamples_through_the_mapping_onto_the_cell_frame():
    p, lay, meta = _scene(turn_deg=4.0, control_points_in_meta=True)
    g = CellGeometry.from_metadata(meta)
    m = cell_mapping(meta)
    W, H = p.width_px, p.height_px
    # a picture whose grey level is the cell's x (cm) where the true mapping puts each pixel
    jj, ii = np.meshgrid(np.arange(W) + 0.5, np.arange(H) + 0.5)
    x_cm = apply_homography(true_mapping(p, lay), np.column_stack([jj.ravel(), ii.ravel()]))[:, 0].reshape(H, W)
    rect, out_g = build_rectifier(g, (H, W), corner_xy=(0.0, 0.0), roll_deg=0.0, mapping=m.H)
    r0, r1, c0, c1 = rect.crop
    out = rect(x_cm[r0:r1, c0:c1].astype(np.float32))
    want = out_g.x_cm(out.shape[1])
    rows = slice(out.shape[0] // 2, None)  # the cell's lower half (its top may leave the turned picture)
    assert np.max(np.abs(out[rows, 1:-1] - want[None, 1:-1])) < 0.01


def _empty_frame(**kw):
    p, lay, meta = _scene(**kw)
    frame = next(iter_frames(p))[1]
    return frame, meta


@pytest.mark.parametrize("turn, polarity, shows", [(4.0, "bright", True), (-3.0, "dark", True),
                                                   (0.0, "bright", False), (0.0, "dark", False)])
def test_ruler_ticks_show_a_turned_camera(turn, polarity, shows):
    frame, meta = _empty_frame(turn_deg=turn, polarity=polarity)
    found, model, cam = calibrate_frame(frame.astype(np.float32), meta)
    ch = choose_calibration(cam, "left", found, length_cm=28.0)
    assert ch.perspective is not None
    assert (ch.perspective["status"] == "shows perspective") is shows, ch.perspective


def test_a_mapping_is_used_not_the_lines():
    frame, meta = _empty_frame(turn_deg=4.0, control_points_in_meta=True)
    found, model, cam = calibrate_frame(frame.astype(np.float32), meta)
    ch = choose_calibration(cam, "left", found, length_cm=28.0, mapping=cell_mapping(meta))
    d = ch.to_dict()
    assert d["used"] == "mapping" and d["rectified"] and "camera.control_points given" in d["evidence"]
    assert d["mapping"]["source"] == "camera.control_points" and "perspective" not in d


def _board_picture(p, lay, squares=(10, 7), side_cm=1.5, origin_cm=(3.0, 2.0)) -> np.ndarray:
    """A checkerboard flat on the glass, rows parallel to the floor, seen by the scene's camera (4x supersampled)."""
    W, H = p.width_px, p.height_px
    s = 4
    jj, ii = np.meshgrid((np.arange(W * s) + 0.5) / s, (np.arange(H * s) + 0.5) / s)
    cm = apply_homography(true_mapping(p, lay), np.column_stack([jj.ravel(), ii.ravel()]))
    bx, by = (cm[:, 0] - origin_cm[0]) / side_cm, (cm[:, 1] - origin_cm[1]) / side_cm
    inside = (bx >= 0) & (bx < squares[0]) & (by >= 0) & (by < squares[1])
    margin = (bx >= -1) & (bx < squares[0] + 1) & (by >= -1) & (by < squares[1] + 1)
    dark = (np.floor(bx).astype(int) + np.floor(by).astype(int)) % 2 == 0
    v = np.where(margin, 230.0, 110.0)
    v = np.where(inside & dark, 25.0, v).reshape(H * s, W * s)
    return cv2.resize(v, (W, H), interpolation=cv2.INTER_AREA).astype(np.uint8)


def test_the_checkerboard_gives_the_mapping():
    p, lay, meta = _scene(turn_deg=4.0)
    img = _board_picture(p, lay)
    b = board_mapping(img, (10, 7), 1.5, meta)
    assert b.n_corners == 9 * 6 and b.rms_px < 0.25
    H = true_mapping(p, lay)
    cm = np.array([[x, y] for x in (0, 7, 14, 21, 28) for y in (0, 4, 8)], float)
    px = apply_homography(np.linalg.inv(H), cm)
    d = apply_homography(b.H, px) - cm
    # the origin is the metadata's corner, an integer pixel: a constant offset of at most ~0.5 px
    assert np.max(np.abs(d - d.mean(axis=0))) < 0.02
    assert np.max(np.abs(d.mean(axis=0))) < 0.75 / lay.px_per_cm
    assert abs(math.hypot(*d.mean(axis=0))) < 0.06
    with pytest.raises(Exception, match="no checkerboard of 8x5"):
        board_mapping(img, (8, 5), 1.5, meta)
