"""The closed wall found with the falling stream in view (`measure.wall_face`), and the metadata
against the image (`calibration_choice`): each distractor on its own, both polarities, both sides,
12-40 px/cm; pictures drawn by `wall_scenes`, not by `heaparchive.synth`."""

from __future__ import annotations

from dataclasses import replace

import pytest

from heaparchive.measure.calibration import find_calibration
from heaparchive.measure.calibration_choice import choose_calibration

from wall_scenes import Corner, pictures, true_wall_col


def _find(c: Corner, *, meta_wall_off: float = 0.0, late: bool = True):
    empty, sand = pictures(c)
    wall_meta = true_wall_col(c) + (meta_wall_off if c.closed_wall == "left" else -meta_wall_off)
    cam = {"px_per_cm": c.px_per_cm, "floor_row_px": c.floor_row, "wall_col_px": int(round(wall_meta))}
    found = find_calibration(empty, px_per_cm=c.px_per_cm, floor_row_px=c.floor_row, wall_col_px=cam["wall_col_px"],
                             closed_wall=c.closed_wall, length_cm=28.0, late=sand if late else None)
    return found, choose_calibration(cam, c.closed_wall, found)


STREAMS = [  # (px/cm, distance from the wall cm, width px)
    (12.0, 0.2, 2.0), (12.0, 1.0, 8.0), (17.0, 0.35, 5.0), (21.0, 0.35, 6.0), (27.0, 0.2, 8.0),
    (34.0, 0.6, 4.0), (40.0, 1.0, 8.0), (40.0, 0.2, 3.0),
]


@pytest.mark.parametrize("ppc,dist,width", STREAMS)
@pytest.mark.parametrize("polarity", ["bright", "dark"])
@pytest.mark.parametrize("side", ["left", "right"])
def test_the_stream_is_not_taken_for_the_wall(ppc, dist, width, polarity, side):
    c = Corner(px_per_cm=ppc, stream_cm=dist, stream_px=width, polarity=polarity, closed_wall=side,
               width=int(30 + 29 * ppc) + 20, height=int(min(16 * ppc, 700)) + 40,
               floor_row=int(min(16 * ppc, 700)), seed=int(ppc * 10 + width))
    found, choice = _find(c)
    assert found is not None
    assert abs(found.wall_col_px - true_wall_col(c)) < 0.5, found.wall_evidence
    assert found.wall_evidence["empty"]["kind"] == "step"
    assert found.wall_evidence["sand"] is not None and found.wall_evidence["sand_vs_empty_px"] < 1.0
    assert choice.used == "image" and not choice.unresolved


@pytest.mark.parametrize("distractor", [{"ticks": True}, {"frame": "darker"}, {"frame": "brighter"}, {"dust": True}])
@pytest.mark.parametrize("polarity", ["bright", "dark"])
def test_each_distractor_on_its_own(distractor, polarity):
    c = replace(Corner(polarity=polarity, seed=3), **distractor)
    found, choice = _find(c)
    assert found is not None and abs(found.wall_col_px - true_wall_col(c)) < 0.5, found.wall_evidence
    assert choice.used == "image" and not choice.unresolved


def test_all_distractors_together_at_low_resolution():
    c = Corner(px_per_cm=12.0, stream_cm=0.25, stream_px=3.0, ticks=True, dust=True, frame="darker",
               width=400, height=240, floor_row=200, seed=5)
    found, choice = _find(c)
    assert found is not None and abs(found.wall_col_px - true_wall_col(c)) < 0.5, found.wall_evidence
    assert choice.used == "image"


@pytest.mark.parametrize("off", [-10.0, 10.0])
@pytest.mark.parametrize("side", ["left", "right"])
def test_a_corner_10_px_off_is_replaced_by_the_image(off, side):
    """The metadata wrong: the empty frame and the sand frame agree, and the image wins."""
    c = Corner(closed_wall=side, seed=7)
    found, choice = _find(c, meta_wall_off=off)
    assert abs(found.wall_col_px - true_wall_col(c)) < 0.5, found.wall_evidence
    assert choice.used == "image" and choice.evidence == "sand frame agrees" and not choice.unresolved
    assert choice.disagreement_px == pytest.approx(10.0, abs=0.6)


def test_a_roll_the_metadata_does_not_state_is_found():
    c = Corner(roll_deg=2.0, seed=8)
    found, choice = _find(c)
    assert found is not None and abs(found.roll_deg - 2.0) < 0.05
    assert choice.used == "image" and abs(choice.roll_deg - 2.0) < 0.05


def test_the_metadata_wins_when_the_image_s_wall_is_unconfirmed():
    """A clean edge 10 px from the metadata's corner and no sand frame to confirm it: the metadata's
    wall is kept (floor only) and the disagreement is unresolved (the calibration flag)."""
    c = Corner(seed=9)
    found, choice = _find(c, meta_wall_off=10.0, late=False)
    assert choice.used == "floor" and choice.evidence == "unconfirmed" and choice.unresolved


def test_the_metadata_wins_over_a_stream_when_the_wall_is_out_of_reach():
    """A wall frame with no contrast (as dark as the back plate: no wall edge at all), the stream the only
    edge near the corner: the empty frame offers the stream; the sand frame, where the heap's sand meets
    the dark frame, sides with the metadata, which is kept without a flag."""
    c = Corner(frame="darker", seed=10)
    c = replace(c, polarity="bright")
    empty, sand = pictures(c)
    # the frame as dark as the back plate in the empty picture: no wall edge there
    empty[:, : c.wall_col] = empty[:, c.wall_col + 2: c.wall_col + 3]  # row by row: the back plate's level
    cam = {"px_per_cm": c.px_per_cm, "floor_row_px": c.floor_row, "wall_col_px": c.wall_col}
    found = find_calibration(empty, px_per_cm=c.px_per_cm, floor_row_px=c.floor_row, wall_col_px=c.wall_col,
                             closed_wall="left", late=sand)
    choice = choose_calibration(cam, "left", found)
    assert found is not None and found.wall_evidence["sand"] is not None
    assert abs(found.wall_evidence["sand"]["col_px"] - c.wall_col) < 0.5
    assert choice.used == "floor" and choice.corner_xy[0] == pytest.approx(c.wall_col)
    assert choice.evidence == "sand frame agrees with the metadata" and not choice.unresolved


@pytest.mark.parametrize("given,status", [(20.0, "disagrees"), (20.59, "agrees")])
def test_ruler_ticks_check_the_scale(given, status):
    """Ticks every cm along the floor: a px_per_cm 3 % off (20.0 for 20.59) disagrees, the right one agrees;
    no ticks and no open end in view: the scale is unchecked."""
    from heaparchive.measure.calibration_choice import scale_check

    c = Corner(px_per_cm=20.59, ticks=True, width=660, seed=11)
    empty, sand = pictures(c)
    found = find_calibration(empty, px_per_cm=given, floor_row_px=c.floor_row, wall_col_px=c.wall_col, late=sand)
    assert found is not None and found.ruler is not None and found.ruler["n_ticks"] >= 20
    assert found.ruler["px_per_cm"] == pytest.approx(20.59, rel=0.005)
    assert scale_check(given, found)["status"] == status
    bare = find_calibration(pictures(replace(c, ticks=False))[0], px_per_cm=given, floor_row_px=c.floor_row,
                            wall_col_px=c.wall_col)
    assert bare.ruler is None and scale_check(given, bare)["status"] == "unchecked"
