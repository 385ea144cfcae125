"""Whole runs: the files and their layout, reproducibility, the stream before t0, the camera metadata against
the truth, both polarities and both walls."""
import csv
import hashlib
import json

import numpy as np
import pytest

from conftest import read_frames

SUMMARY_KEYS = ["regime", "X_c_min_cm", "h_meas_cm", "F_in_cm2_s", "mode", "h_cm", "h0_cm", "X_c_cm", "t_c_s",
                "theta_s_deg", "theta_s_chord_deg", "avalanche_times_s", "t_outlet_s", "video_start_s",
                "px_per_cm", "wall_col_px", "closed_wall", "floor_row_px", "fps", "frames", "roll_deg"]
SERIES_KEYS = ["t", "X", "theta_deg", "theta_chord_deg", "area", "apex", "h", "phase"]


def _sha(path):
    return hashlib.sha256(open(path, "rb").read()).hexdigest()


def test_layout_of_the_files(tiny_run):
    p = tiny_run()
    tr = json.load(open(p["truth"]))
    assert list(tr["summary"]) == SUMMARY_KEYS
    assert list(tr["series"]) == SERIES_KEYS
    assert tr["summary"]["regime"] == "intermittent"
    n = tr["summary"]["frames"]
    assert all(len(v) == n for v in tr["series"].values())
    assert len(read_frames(p["video"])) == n
    meta = json.load(open(p["meta"]))
    assert meta["feed"] == {"mode": "fixed", "h_cm": 2.0}
    assert set(meta["camera"]) == {"px_per_cm", "floor_row_px", "wall_col_px", "fps"}
    rows = list(csv.reader(open(p["rig_log"])))
    assert rows[0] == ["t_s", "event", "container_cm"]
    ts = [float(r[0]) for r in rows[1:]]
    c = [float(r[2]) for r in rows[1:]]
    assert ts == sorted(ts) and ts[0] == 0.0
    assert min(c) >= 2.0 - 0.1 - 1e-9 and max(c) > c[0]  # the container rises in fixed mode
    s = tr["series"]
    t = np.array(s["t"])
    h = np.array(s["h"])
    assert np.all(np.abs(h[t >= 0.5] - 2.0) < 0.35)  # step 0.2 cm; avalanches lower the apex


def test_truth_consistent_with_series(tiny_run):
    tr = json.load(open(tiny_run(duration_s=4.0)["truth"]))
    S, s = tr["summary"], tr["series"]
    t, X = np.array(s["t"]), np.array(s["X"])
    i = int(np.searchsorted(t, S["t_c_s"]))
    assert s["phase"][i] == "plateau" and all(p in ("empty", "continuous") for p in s["phase"][:i])
    assert X[i] == pytest.approx(S["X_c_cm"], abs=1e-9)
    assert np.all(np.diff(X[:i]) >= 0) and X[i - 1] < S["X_c_cm"]
    th = np.array([np.nan if v is None else v for v in s["theta_deg"]])
    assert S["theta_s_deg"] == pytest.approx(np.nanmean(th[t >= S["t_c_s"]]))
    c = (t >= 0) & (t <= S["t_c_s"])
    assert S["h_meas_cm"] == pytest.approx(np.mean(np.array(s["h"])[c]))
    assert S["video_start_s"] == pytest.approx(t[0])
    A = np.array(s["area"])
    m = t > 0.1
    assert np.polyfit(t[m], A[m], 1)[0] == pytest.approx(S["F_in_cm2_s"], rel=0.005)
    assert all(S["t_c_s"] < a <= t[-1] for a in S["avalanche_times_s"]) and S["avalanche_times_s"]


@pytest.mark.parametrize("codec", ["h264", "mjpeg", "ffv1"])
def test_same_seed_same_bytes(tiny_run, codec):
    a = tiny_run("a", seed=5, codec=codec, duration_s=1.5)
    b = tiny_run("b", seed=5, codec=codec, duration_s=1.5)
    for k in a:
        assert _sha(a[k]) == _sha(b[k]), k
    c = tiny_run("c", seed=6, codec=codec, duration_s=1.5)
    assert _sha(c["video"]) != _sha(a["video"])


def _stream_contrast(frames, tr, meta_cols):
    """Mean |stream column - background columns| over the rows between the hopper and the floor, per frame."""
    S = tr["summary"]
    ppc, wall, floor = S["px_per_cm"], S["wall_col_px"], S["floor_row_px"]
    sign = 1 if S["closed_wall"] == "left" else -1
    xs = tr["rigsim"]["params"]["stream_offset_cm"]
    col = int(wall + sign * xs * ppc)
    far = int(wall + sign * 6.0 * ppc)
    c_top = tr["rigsim"]["params"]["h_cm"] or tr["rigsim"]["params"]["h0_cm"]
    r0, r1 = int(floor - 0.8 * c_top * ppc), int(floor - 2)
    return np.array([np.abs(f[r0:r1, col] - f[r0:r1, far]).mean() for f in frames])


def test_stream_visible_before_t0(tiny_run):
    p = tiny_run(lead_s=1.0, stream_width_px=4, stream_offset_cm=0.35, duration_s=1.6)
    tr = json.load(open(p["truth"]))
    frames = read_frames(p["video"])
    t = np.array(tr["series"]["t"])
    con = _stream_contrast(frames, tr, None)
    before = (t < -0.2)
    assert np.all(np.array(tr["series"]["area"])[before] == 0)
    assert np.median(con[before]) > 25  # the stream is there, well before the first grains land
    # flickering: the stream's grain texture changes from frame to frame
    S = tr["summary"]
    sign = 1 if S["closed_wall"] == "left" else -1
    col = int(S["wall_col_px"] + sign * 0.35 * S["px_per_cm"])
    r0, r1 = int(S["floor_row_px"] - 1.5 * S["px_per_cm"]), int(S["floor_row_px"] - 2)
    diffs = [np.abs(frames[i + 1][r0:r1, col] - frames[i][r0:r1, col]).mean() for i in range(5)]
    assert min(diffs) > 5


def test_late_flow_has_no_stream_before(tiny_run):
    p = tiny_run(lead_s=1.0, late_flow=True, stream_width_px=4, duration_s=1.6)
    tr = json.load(open(p["truth"]))
    con = _stream_contrast(read_frames(p["video"]), tr, None)
    t = np.array(tr["series"]["t"])
    assert np.median(con[t < -0.3]) < 8 and np.median(con[(t > 0.1) & (t < 0.5)]) > 25


def test_negative_lead_heap_present_at_frame_0(tiny_run):
    tr = json.load(open(tiny_run(lead_s=-1.0, duration_s=1.5)["truth"]))
    assert tr["summary"]["video_start_s"] == pytest.approx(1.0)
    assert tr["series"]["area"][0] == pytest.approx(2.0, rel=0.01)


def test_metadata_written_vs_truth(tiny_run):
    p = tiny_run(px_per_cm=20.59, width=640, height=480, meta_px_per_cm=20.0, corner_error_px=(3, -2),
                 roll_deg=1.2, duration_s=1.0)
    cam = json.load(open(p["meta"]))["camera"]
    S = json.load(open(p["truth"]))["summary"]
    assert cam["px_per_cm"] == 20.0 and S["px_per_cm"] == 20.59
    assert cam["wall_col_px"] == round(S["wall_col_px"]) + 3
    assert cam["floor_row_px"] == round(S["floor_row_px"]) - 2
    assert "roll_deg" not in cam and S["roll_deg"] == 1.2


def test_roll_tilts_the_floor(tiny_run):
    p = tiny_run(px_per_cm=20.0, width=640, height=480, roll_deg=2.0, duration_s=0.5, codec="ffv1", closed_wall="left")
    S = json.load(open(p["truth"]))["summary"]
    f = read_frames(p["video"])[0]

    def edge_row(col):
        g = np.diff(f[:, col])
        r = int(S["floor_row_px"])
        win = slice(r - 20, r + 20)
        return r - 20 + int(np.argmax(np.abs(g[win])))
    c_near, c_far = int(S["wall_col_px"]) + 40, int(S["wall_col_px"]) + 440
    # counter-clockwise: the floor rises (smaller row) toward the right
    dy = edge_row(c_near) - edge_row(c_far)
    assert dy == pytest.approx(400 * np.tan(np.radians(2.0)), abs=3)


@pytest.mark.parametrize("polarity", ["front", "back"])
@pytest.mark.parametrize("wall", ["left", "right"])
def test_sand_on_the_right_side(tiny_run, polarity, wall):
    p = tiny_run(polarity=polarity, closed_wall=wall, codec="ffv1", duration_s=3.0)
    tr = json.load(open(p["truth"]))
    S = tr["summary"]
    fr = read_frames(p["video"])
    ppc, wall_c, floor = S["px_per_cm"], S["wall_col_px"], S["floor_row_px"]
    sign = 1 if wall == "left" else -1
    row = int(floor - 0.4 * ppc)
    inside = int(wall_c + sign * 1.2 * ppc)     # on the heap, near the wall
    mirror = int(wall_c - sign * 1.2 * ppc)     # the same distance on the other side: the wall band
    far = int(wall_c + sign * 20 * ppc)         # the empty cell far away
    first, last = fr[0], fr[-1]
    assert tr["series"]["X"][-1] > 2.0
    d = last[row - 2:row + 3, inside - 2:inside + 3].mean() - first[row - 2:row + 3, inside - 2:inside + 3].mean()
    assert (d > 40) if polarity == "front" else (d < -40)
    for c in (mirror, far):
        if 0 <= c < last.shape[1]:
            assert abs(last[row - 2:row + 3, c - 2:c + 3].mean() - first[row - 2:row + 3, c - 2:c + 3].mean()) < 10


@pytest.mark.slow
def test_until_open_end(tiny_run):
    """A heap that reaches the open end before any transition: regime continuous, X_c_min the cell length,
    the heap frozen after t_outlet while the run goes on."""
    p = tiny_run(F_in=4.0, X_c=40.0, mode="variable", h_cm=None, h0_cm=25.0, until_open=True, after_open_s=1.0,
                 duration_s=None, closed_wall="left")
    tr = json.load(open(p["truth"]))
    S, s = tr["summary"], tr["series"]
    assert S["regime"] == "continuous" and S["X_c_cm"] is None and S["t_c_s"] is None
    assert S["X_c_min_cm"] == pytest.approx(28.0, abs=0.01)
    t = np.array(s["t"])
    assert t[-1] > S["t_outlet_s"] + 0.9
    after = t > S["t_outlet_s"] + 0.05
    assert set(np.array(s["phase"])[after]) == {"open"}
    assert np.ptp(np.array(s["area"])[after]) == 0.0
