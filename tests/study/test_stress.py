"""Accuracy under the stresses a real rig produces (docs/stress.md).

Levels: sensor noise 8 grey levels (a 30 fps 8-bit camera gives ~2-6), frame
jitter 2 ms (a hardware-clocked camera stays well under 1 ms), light drift
5 % per minute, 1 % dropped frames (USB cameras drop some, rarely). Targets
are `heaparchive.study.accuracy.TARGETS`: X_c within 3 %, t_c within 0.5 s,
theta_s within 0.75 deg, F_in within 2 %; only the dropped-frames case on a
constant-frame-rate container is relaxed (see its docstring). Small scenes
(320x240, 30 fps, MJPEG) keep the file fast; the full-size case is slow.
"""

from __future__ import annotations

import pytest

from heaparchive.study.runner import run_case, scene_errors
from heaparchive.study.stress import QUICK_BASE, TARGETS, format_table, stress_table

SMALL = {**QUICK_BASE, "width_px": 320, "height_px": 240, "fps": 30.0, "codec": "mjpeg"}
FULL = {**SMALL, "width_px": 640, "height_px": 480}

REAL_RIG = [
    ("jitter-2ms", dict(frame_jitter_s=0.002), 1),
    ("drift-5pc-per-min", dict(light_drift=0.05), 2),
    ("dimming-5pc-per-min", dict(light_drift=-0.05), 3),
    ("all-at-once", dict(noise=6.0, frame_jitter_s=0.002, light_drift=0.05), 4),
]


def check(e: dict, tol: dict = TARGETS) -> None:
    assert e["regime_ok"], e
    missing = [k for k in tol if e[k] is None]
    assert not missing, f"not measured: {missing}; all errors: {e}"
    bad = {k: e[k] for k in tol if abs(e[k]) > tol[k]}
    assert not bad, f"outside tolerance: {bad}; all errors: {e}"


def test_noise_8_through_stress_table(tmp_path):
    """Noise 8 grey levels (above a real 8-bit sensor's 2-6), run through the
    study's own entry points, so `stress_table` and `format_table` are covered."""
    rows = stress_table({"noise": [8.0]}, seeds=(0,), base=SMALL, workdir=tmp_path)
    [row] = rows
    assert {"axis", "level", "seed", "X_c_rel_err", "t_c_err_s", "theta_s_err_deg", "F_in_rel_err",
            "regime_ok"} <= set(row)
    assert (row["axis"], row["level"], row["seed"], row["error"]) == ("noise", 8.0, 0, None)
    check(row)
    table = format_table(rows)
    assert table.splitlines()[2].startswith("noise") and "*" not in table.splitlines()[2]
    assert not any(tmp_path.iterdir()), "case folders are removed unless keep=True"


@pytest.mark.parametrize("name,stress,seed", REAL_RIG, ids=[n for n, _, _ in REAL_RIG])
def test_real_rig_levels(tmp_path, name, stress, seed):
    found, truth = run_case({**SMALL, **stress, "seed": seed}, tmp_path)
    check(scene_errors(found, truth))


def test_dropped_frames_constant_rate_container(tmp_path):
    """1 % dropped frames in a constant-frame-rate container: relaxed F_in and t_c.

    The generator writes the surviving frames at a constant rate (pts = index)
    and the metadata gives camera.fps, so the pipeline's clock is index / fps:
    every dropped frame pulls the later frames 1/fps earlier. The clock is
    compressed by about the drop fraction p, so F_in comes out ~p too high and
    t_c ~p * t_c too early (random drops cluster, so up to ~1.5 p). Nothing in
    such a file tells that a frame is missing. X_c and theta_s are lengths and
    angles, not times, and keep the full targets. The remedy is a container
    with true timestamps (next test)."""
    p = 0.01
    found, truth = run_case({**SMALL, "drop_frames": p, "seed": 5}, tmp_path)
    e = scene_errors(found, truth)
    tol = {**TARGETS, "F_in_rel_err": TARGETS["F_in_rel_err"] + 2 * p,
           "t_c_err_s": TARGETS["t_c_err_s"] + 2 * p * truth["t_c_s"]}
    check(e, tol)


def test_dropped_frames_with_true_timestamps(tmp_path):
    """5 % dropped frames in a container whose packet timestamps are the true
    capture times (MKV, no camera.fps in the metadata): the probe takes the
    frame times from the pts, so the full targets hold even at 5x the real-rig
    drop rate."""
    found, truth = run_case({**SMALL, "drop_frames": 0.05, "seed": 6}, tmp_path, pts=True)
    check(scene_errors(found, truth))


@pytest.mark.slow
@pytest.mark.parametrize("seed", [7, 8])
def test_real_rig_full_size_all_stresses(tmp_path, seed):
    """640x480, every real-rig stress at once: noise 8, jitter 2 ms, drift
    5 %/min and 1 % dropped frames with true timestamps."""
    params = {**FULL, "noise": 8.0, "frame_jitter_s": 0.002, "light_drift": 0.05, "drop_frames": 0.01,
              "seed": seed}
    found, truth = run_case(params, tmp_path, pts=True)
    check(scene_errors(found, truth))


def test_high_noise_with_the_container_frozen_into_the_reference(tmp_path):
    """Noise 24 grey levels (4-10 x a real sensor) with the container in view
    when the reference frames are taken. Until measure step version 3 the
    reference repair failed from ~15 (docs/stress.md): the grey-level tolerance
    that grows the container's extent scaled with the per-frame noise, not with
    the noise of the median reference."""
    found, truth = run_case({**FULL, "noise": 24.0, "seed": 0}, tmp_path)
    check(scene_errors(found, truth))
