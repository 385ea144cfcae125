"""Camera effects of the generator (`heaparchive.synth.camera`): roll about the
cell's corner, radial lens distortion, a hand crossing the frame, and a scale
set by hand. Ordinary scenes are unchanged by all of it."""

from __future__ import annotations

import hashlib
import json
import math

import numpy as np
import pytest
from typer.testing import CliRunner

from _synth_helpers import TINY
from heaparchive._cli.app import app
from heaparchive.errors import InputError
from heaparchive.synth import Layout, SceneParams, iter_frames, simulate
from heaparchive.synth.camera import corner_edge_xy, distort_edge_xy, lens_model
from heaparchive.synth.meta import metadata_dict

#: sha256 over every frame of the TINY scene, taken before the camera effects existed
_FRAMES_SHA256 = {
    "bright": ("b708f4d6e3fa3c94e7ec858e25b32753f5ec810af43f9c674b52846a7c14f0d8", {}),
    "dark": ("b3af29cb9d7e3edd8014258d1d5b5455e7f9c49ebc112f3ec71b9544b103764b", {"polarity": "dark"}),
    "right": ("a603c567c93ff29b531c9b25ecbce5441e93b0a7597c0f73ab75223aad39d054", {"closed_wall": "right"}),
}


def _first_frame(**kw) -> np.ndarray:
    return next(iter(iter_frames(**{**TINY, **kw})))[1]


def _floor_edge(img: np.ndarray, cols: np.ndarray, expected: np.ndarray, polarity: str,
                half: int = 2) -> np.ndarray:
    """Sub-pixel row (edge coordinates) of the floor's top edge in each column:
    the largest vertical step from the back plate to the floor (brighter
    downwards when front-lit, darker when back-lit; the floor's bottom edge
    steps the other way) within `half` rows of the expected edge, refined by a
    parabola through its neighbours."""
    sign = 1.0 if polarity == "bright" else -1.0
    g = sign * np.diff(img.astype(np.float64), axis=0)  # g[r]: step at edge r + 1
    out = []
    for c, e in zip(cols, expected):
        lo = int(round(e)) - 1 - half
        win = g[lo:lo + 2 * half + 1, c]
        k = int(np.argmax(win))
        d = 0.0
        if 0 < k < win.size - 1:
            a, b, cc = win[k - 1], win[k], win[k + 1]
            den = a - 2 * b + cc
            d = 0.5 * (a - cc) / den if den != 0 else 0.0
        out.append(lo + k + 1 + d)
    return np.array(out)


def _floor_cols(p: SceneParams, lay: Layout) -> np.ndarray:
    """Columns over the empty floor, clear of the wall and the open end."""
    n = int(round(p.length_cm * lay.px_per_cm))
    left = np.arange(lay.wall_col_left + 12, lay.wall_col_left + n - 12)
    return p.width_px - 1 - left if lay.mirrored else left


@pytest.mark.parametrize("case", sorted(_FRAMES_SHA256))
def test_ordinary_frames_unchanged(case):
    digest, kw = _FRAMES_SHA256[case]
    h = hashlib.sha256()
    for _, img in iter_frames(**TINY, **kw):
        h.update(img.tobytes())
    assert h.hexdigest() == digest


def test_defaults_leave_run_id_and_metadata_camera_alone():
    p = SceneParams()
    assert p.derived_run_id == "synth-fixed-F2.68-h1.5-s0"
    assert SceneParams(roll_deg=1.0).derived_run_id != p.derived_run_id
    cam = metadata_dict(p, Layout.for_params(p), truth_name="x")["camera"]
    assert set(cam) == {"px_per_cm", "floor_row_px", "wall_col_px", "fps"}


@pytest.mark.parametrize("roll, polarity, wall", [(3.0, "bright", "left"), (-2.0, "dark", "left"),
                                                  (2.5, "bright", "right"), (-3.0, "dark", "right")])
def test_roll_tilts_the_floor_about_the_corner(roll, polarity, wall):
    p = SceneParams(**TINY, roll_deg=roll, polarity=polarity, closed_wall=wall)
    lay = Layout.for_params(p)
    img = _first_frame(roll_deg=roll, polarity=polarity, closed_wall=wall)
    cx, cy = corner_edge_xy(lay)
    cols = _floor_cols(p, lay)
    slope_true = -math.tan(math.radians(roll))
    rows = _floor_edge(img, cols, cy + slope_true * (cols + 0.5 - cx), polarity)
    slope, icpt = np.polyfit(cols + 0.5, rows, 1)
    assert abs(math.degrees(math.atan(-slope)) - roll) < 0.05
    assert abs(slope * cx + icpt - cy) < 0.3  # the line passes through the corner
    # a user measures the corner where it was: the metadata is that of a level camera
    meta = metadata_dict(p, lay, truth_name="x")["camera"]
    assert (meta["floor_row_px"], meta["wall_col_px"]) == (lay.floor_row_px, lay.wall_col_px)
    assert "roll_deg" not in meta
    cam = simulate(p)["camera"]
    assert cam["roll_deg"] == roll and cam["floor_row_px"] == lay.floor_row_px


@pytest.mark.parametrize("wall", ["left", "right"])
def test_barrel_distortion_bows_the_floor(wall):
    k1 = -0.2
    p = SceneParams(**TINY, k1=k1, closed_wall=wall, camera_model_in_meta=True)
    lay = Layout.for_params(p)
    img = _first_frame(k1=k1, closed_wall=wall)
    cols = _floor_cols(p, lay)
    xs = np.linspace(-20, p.width_px + 20, 2000)
    curve = distort_edge_xy(p, np.column_stack([xs, np.full_like(xs, lay.floor_row_px)]))
    expected = np.interp(cols + 0.5, curve[:, 0], curve[:, 1])
    rows = _floor_edge(img, cols, expected, "bright")
    centre = np.argmin(np.abs(cols + 0.5 - p.width_px / 2))
    bow = expected[[0, -1]] - expected[centre]
    assert np.all(bow < -2.0)  # barrel: the ends of the floor bend up by px
    assert np.allclose(rows[[0, -1]] - rows[centre], bow, atol=0.35)
    assert np.max(np.abs(rows - expected)) < 0.4
    # the metadata's corner is where the distorted picture shows it; the scale at the centre
    meta = metadata_dict(p, lay, truth_name="x")["camera"]
    x, y = distort_edge_xy(p, np.array([corner_edge_xy(lay)]))[0]
    assert meta["floor_row_px"] == round(y) < lay.floor_row_px
    assert meta["wall_col_px"] == round(x) - (wall == "right")
    assert meta["px_per_cm"] == lay.px_per_cm
    assert meta["model"] == lens_model(p) and meta["model"]["dist"][0] == k1
    truth = simulate(p)["camera"]
    assert truth["model"]["dist"] == [k1, 0.0, 0.0, 0.0, 0.0]
    assert truth["model"]["matrix"] == [[320.0, 0.0, 159.5], [0.0, 320.0, 119.5], [0.0, 0.0, 1.0]]
    assert "model" not in metadata_dict(p.replace(camera_model_in_meta=False), lay, truth_name="x")["camera"]


def test_hand_only_in_its_window():
    kw = dict(TINY, occluder_t_s=0.6)
    plain = list(iter_frames(**TINY))
    hand = list(iter_frames(**kw, occluder="hand"))
    win = simulate(**kw, occluder="hand")["camera"]["occluder"]
    assert win == {"kind": "hand", "t_start_s": 0.6, "t_end_s": 1.3}
    inside = 0
    for (t, a), (_, b) in zip(plain, hand):
        if not win["t_start_s"] <= t < win["t_end_s"]:
            assert np.array_equal(a, b)
            continue
        diff = np.abs(a.astype(int) - b.astype(int)) > 30
        if 0.2 < (t - win["t_start_s"]) / 0.7 < 0.8:
            inside += 1
            assert diff.sum() > 0.5 * math.pi * 1.5 * 3.0 * Layout.for_params(SceneParams(**TINY)).px_per_cm ** 2
            assert abs(np.median(b[diff]) - 120) < 15
    assert inside >= 4
    # the heap goes on underneath: the truth does not see the hand
    assert simulate(**kw, occluder="hand")["series"] == simulate(**TINY)["series"]


def test_hand_passes_during_the_continuous_regime_by_default():
    doc = simulate(width_px=320, height_px=240, fps=15.0, h_cm=0.5, duration_s=9.0, seed=3, occluder="hand")
    t0, t1 = doc["camera"]["occluder"]["t_start_s"], doc["camera"]["occluder"]["t_end_s"]
    t_c_video = doc["summary"]["t_c_s"] + doc["summary"]["t0_video_s"]
    assert doc["summary"]["t0_video_s"] < t0 < t1 < t_c_video
    assert simulate(width_px=320, height_px=240, fps=15.0, h_cm=0.5, duration_s=9.0,
                    seed=3)["camera"]["occluder"] is None


@pytest.mark.parametrize("polarity", ["bright", "dark"])
def test_px_per_cm_override_low_resolution_close_container(polarity):
    p = SceneParams(width_px=480, height_px=360, px_per_cm=12.0, h_cm=1.0, polarity=polarity,
                    fps=15.0, duration_s=2.0)
    meta = metadata_dict(p, Layout.for_params(p), truth_name="x")
    assert meta["camera"]["px_per_cm"] == 12.0 and meta["feed"]["h_cm"] == 1.0
    frames = list(iter_frames(p))
    assert frames[-1][1].shape == (360, 480)
    assert simulate(p.replace(duration_s=None))["summary"]["regime"] == "intermittent"


def test_px_per_cm_refused_when_the_cell_does_not_fit():
    with pytest.raises(InputError, match=r"SceneParams\.px_per_cm: expected at most 15\.429"):
        SceneParams(width_px=480, height_px=360, px_per_cm=16.0)
    auto = Layout.for_params(SceneParams(width_px=480, height_px=360)).px_per_cm
    assert SceneParams(width_px=480, height_px=360, px_per_cm=auto).px_per_cm == auto
    with pytest.raises(InputError, match="px_per_cm"):
        SceneParams(px_per_cm=0.0)


@pytest.mark.parametrize("field, value", [("roll_deg", 5.5), ("k1", -0.31), ("occluder", "cat"),
                                          ("occluder_t_s", -1.0), ("camera_model_in_meta", 1)])
def test_camera_fields_validated(field, value):
    with pytest.raises(InputError, match=f"SceneParams.{field}"):
        SceneParams(**{field: value})


def test_cli_options(tmp_path):
    res = CliRunner().invoke(app, ["synth", str(tmp_path), "--width", "320", "--height", "240", "--fps", "10",
                                   "--duration", "1", "--t0", "0.5", "--h", "1.0", "--codec", "png", "--roll-deg", "1.5",
                                   "--k1", "-0.05", "--occluder", "hand", "--occluder-t", "0.2",
                                   "--px-per-cm", "9", "--camera-model-in-meta", "--json"])
    assert res.exit_code == 0, res.output
    meta = json.loads((tmp_path / "run.json").read_text())
    synth = meta["synthetic"]
    assert (synth["roll_deg"], synth["k1"], synth["occluder"], synth["occluder_t_s"], synth["px_per_cm"]) == \
        (1.5, -0.05, "hand", 0.2, 9.0)
    assert meta["camera"]["px_per_cm"] == 9.0 and "model" in meta["camera"]
    truth = json.loads((tmp_path / "run.truth.json").read_text())["camera"]
    assert truth["roll_deg"] == 1.5 and truth["occluder"]["t_start_s"] == 0.2
