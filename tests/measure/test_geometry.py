import numpy as np
import pytest

from heaparchive.errors import InputError
from heaparchive.measure import CellGeometry


META = {"camera": {"px_per_cm": 10.0, "floor_row_px": 220, "wall_col_px": 12}, "cell": {"closed_wall": "left", "length_cm": 28.0}}


def test_from_metadata_defaults_and_values():
    g = CellGeometry.from_metadata(META)
    assert (g.px_per_cm, g.floor_row_px, g.wall_col_px, g.closed_wall, g.length_cm) == (10.0, 220, 12, "left", 28.0)
    g2 = CellGeometry.from_metadata({"camera": {"px_per_cm": 34, "floor_row_px": 742, "wall_col_px": 24}})
    assert g2.closed_wall == "left" and g2.length_cm == 28.0
    assert CellGeometry(**g.to_dict()) == g


@pytest.mark.parametrize(
    "patch, match",
    [
        ({"camera": {"floor_row_px": 220, "wall_col_px": 12}}, r"camera\.px_per_cm"),
        ({"camera": {"px_per_cm": -1, "floor_row_px": 220, "wall_col_px": 12}}, r"camera\.px_per_cm"),
        ({"camera": {"px_per_cm": 10, "floor_row_px": "220", "wall_col_px": 12}}, r"camera\.floor_row_px"),  # 2.5: sub-pixel, kept
        ({"camera": {"px_per_cm": 10, "floor_row_px": -2.5, "wall_col_px": 12}}, r"camera\.floor_row_px"),
        ({"cell": {"closed_wall": "top"}}, r"cell\.closed_wall"),
    ],
)
def test_from_metadata_refuses(patch, match):
    meta = {**META, **patch}
    with pytest.raises(InputError, match=match):
        CellGeometry.from_metadata(meta)


def test_roi_left_and_right_mirror():
    H, W = 240, 320
    frame = np.random.default_rng(0).integers(0, 255, (H, W), dtype=np.uint8)
    gl = CellGeometry(10.0, 220, 12, "left", 28.0)
    roi_l = gl.orient(frame)
    assert roi_l.shape == (220, 280)
    assert np.array_equal(roi_l, frame[:220, 12:292])
    # the mirrored image with the mirrored wall column gives the same ROI
    gr = CellGeometry(10.0, 220, W - 1 - 12, "right", 28.0)
    roi_r = gr.orient(frame[:, ::-1].copy())
    assert roi_r.shape == roi_l.shape
    assert np.array_equal(roi_r, roi_l)
    # stacks
    st = np.stack([frame, frame])
    assert gl.orient(st).shape == (2, 220, 280)


def test_roi_clipped_to_frame():
    g = CellGeometry(20.0, 500, 10, "left", 28.0)  # floor and cell end outside a 320x240 frame
    r = g.roi((240, 320))
    assert (r.row1, r.col0, r.col1) == (240, 10, 320)
    with pytest.raises(InputError, match="empty"):
        CellGeometry(20.0, 100, 400, "left").roi((240, 320))


def test_coordinates():
    g = CellGeometry(10.0, 220, 12)
    x = g.x_cm(5)
    assert np.allclose(x, [0.05, 0.15, 0.25, 0.35, 0.45])
    y = g.y_cm(220)
    assert y[-1] == pytest.approx(0.05) and y[0] == pytest.approx(21.95)
