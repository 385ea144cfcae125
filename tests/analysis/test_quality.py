"""Self-checks on noisy synthetic series: each fires on a run made to break
it, and none fires on clean runs."""

from __future__ import annotations

import json

import numpy as np
import pytest

from _noisy_runs import noisy_run
from heaparchive.analysis.quality import CHECK_NAMES, QualityInputs, run_quality
from heaparchive.analysis.uncertainty import run_stderrs

CLEAN = [dict(F=2.68, h=1.5, ppc=20.0, seed=0), dict(F=1.5, h=3.0, ppc=30.0, noise_px=0.8, seed=1),
         dict(F=3.2, h=2.0, ppc=14.0, noise_px=0.4, fps=50.0, seed=2)]


@pytest.fixture(scope="module")
def base():
    return noisy_run(**CLEAN[0])


def _quality(run, calibration=None, **changes):
    inp = run.inputs(**changes)
    return run_quality(QualityInputs.from_meta(inp, run.meta, stderrs=run_stderrs(inp), calibration=calibration))


def _flags(q) -> set[str]:
    return {f["name"] for f in q.to_dict()["flags"]}


@pytest.mark.parametrize("case", CLEAN)
def test_clean_noisy_runs_raise_no_flag(case):
    q = _quality(noisy_run(**case))
    d = q.to_dict(full=True)
    assert d["status"] == "ok", d["flags"]
    assert d["flags"] == []
    names = {c["name"] for c in d["checks"]}
    assert {"h_vs_feed", "mass_balance", "sqrt_law", "early_transition", "t0_vs_first_change",
            "dropped_frames", "avalanche_count", "stderr_large"} <= names
    assert names <= set(CHECK_NAMES)
    json.dumps(d, allow_nan=False)


def test_shape_of_the_quality_block(base):
    q = _quality(base, h=base.series["h"] + 1.0)
    d = q.to_dict()
    assert set(d) == {"status", "flags", "notes"} and d["status"] == "suspect"
    for f in d["flags"]:
        assert set(f) == {"name", "value", "threshold", "message"} and f["message"]
    full = q.to_dict(full=True)
    assert all(set(c) == {"name", "value", "threshold", "passed"} for c in full["checks"])
    assert {c["name"] for c in full["checks"] if not c["passed"]} == {f["name"] for f in d["flags"] + d["notes"]}


def test_h_offset_by_1_cm_is_flagged(base):
    q = _quality(base, h=base.series["h"] + 1.0)
    assert "h_vs_feed" in _flags(q)
    f = next(f for f in q.to_dict()["flags"] if f["name"] == "h_vs_feed")
    assert f["value"] == pytest.approx(1.0, abs=0.05) and f["threshold"] >= 0.2


def test_mass_lost_after_the_transition_is_flagged(base):
    t = base.series["t_video_s"] - base.tr["t0_video_s"]
    lost = 0.3 * base.tr["F_in_cm2_s"] * np.clip(t - base.tr["t_c_s"], 0, None)
    assert "mass_balance" in _flags(_quality(base, area=base.series["area"] - lost))


def test_a_stall_at_half_a_centimetre_is_an_early_transition(base):
    t = base.series["t_video_s"] - base.tr["t0_video_s"]
    X = base.series["X"].copy()
    X[(t >= 0.2) & (t <= 1.0)] = 0.5
    tr = {**base.tr, "t_c_s": 0.2, "X_c_cm": 0.5, "t_c_video_s": base.tr["t0_video_s"] + 0.2}
    assert "early_transition" in _flags(_quality(base, X=X, tr=tr))


def test_the_sqrt_law_breaks_when_X_is_wrong(base):
    t = base.series["t_video_s"] - base.tr["t0_video_s"]
    X = base.series["X"] * np.where((t > 2) & (t < 6), 0.9, 1.0)  # the toe hidden for a while
    assert "sqrt_law" in _flags(_quality(base, X=X))


def test_a_hand_hiding_the_toe_for_a_moment_does_not_break_the_sqrt_law(base):
    """0.7 s of X wrong (a hand passing in front of the toe) must not pull the a + b t + c X fit."""
    t = base.series["t_video_s"] - base.tr["t0_video_s"]
    X = base.series["X"] * np.where((t > 4) & (t < 4.7), 0.6, 1.0)
    assert "sqrt_law" not in _flags(_quality(base, X=X))


def test_a_stream_flicking_a_blob_before_t0_is_not_a_first_change(base):
    """Before t0 the stream's landing spot may flick a blob of sand-grey in and out (most frames 0: no
    noise in the second differences); the first change is the heap's, not the blob's."""
    s = {k: v.copy() for k, v in base.series.items()}
    t = s["t_video_s"] - base.tr["t0_video_s"]
    pre = np.flatnonzero(t < 0)
    blob = 25.0 / base.meta["camera"]["px_per_cm"] ** 2  # a 5x5 px blob (cm^2), in 3 frames in a row
    s["area"][pre[-12:-9]] = blob
    q = _quality(base, **s)
    assert "t0_vs_first_change" not in _flags(q)
    tr = {**base.tr, "t0_video_s": base.tr["t0_video_s"] + 0.5}
    assert "t0_vs_first_change" in _flags(_quality(base, tr=tr, **s))


def test_dropped_frames_are_flagged(base):
    rng = np.random.default_rng(5)
    keep = rng.random(base.series["t_video_s"].size) >= 0.03
    keep[0] = True
    s = {k: v[keep] for k, v in base.series.items()}
    assert "dropped_frames" in _flags(_quality(base, **s))


def test_repeated_frames_are_flagged(base):
    s = {k: v.copy() for k, v in base.series.items()}
    t = s["t_video_s"] - base.tr["t0_video_s"]
    idx = np.flatnonzero(t > 1)[::20]  # 5 % of the frames are copies of the one before
    for k in ("area", "X", "theta"):
        s[k][idx] = s[k][idx - 1]
    assert "dropped_frames" in _flags(_quality(base, **s))


def test_t0_far_from_the_first_change_is_flagged(base):
    tr = {**base.tr, "t0_video_s": base.tr["t0_video_s"] + 0.5}
    assert "t0_vs_first_change" in _flags(_quality(base, tr=tr))


def test_too_few_avalanches_for_the_sawtooth_are_flagged(base):
    tr = {**base.tr, "n_avalanches": 1}
    assert "avalanche_count" in _flags(_quality(base, tr=tr))


@pytest.mark.parametrize("cal, flag", [
    ({"found": True, "disagreement_px": 5.0, "disagreement_deg": 0.1, "bow_px": 0.2, "residual_px": 0.3}, "calibration"),
    ({"found": True, "disagreement_px": 0.5, "disagreement_deg": 0.6, "bow_px": 0.2, "residual_px": 0.3}, "calibration"),
    ({"found": True, "disagreement_px": 0.5, "disagreement_deg": None, "bow_px": 2.5, "residual_px": 0.3}, "calibration"),
    ({"found": False, "disagreement_px": None, "disagreement_deg": None, "bow_px": None, "residual_px": None},
     "calibration_not_found"),
])
def test_calibration_disagreement_is_flagged(base, cal, flag):
    assert flag in _flags(_quality(base, calibration=cal))


def test_consistent_or_missing_calibration_raises_nothing(base):
    good = {"found": True, "disagreement_px": 1.0, "disagreement_deg": 0.1, "bow_px": 0.8, "residual_px": 0.3}
    assert _quality(base, calibration=good).status == "ok"
    q = _quality(base, calibration=None)
    assert q.status == "ok" and "calibration" not in {c["name"] for c in q.to_dict(full=True)["checks"]}


def test_calibration_from_the_floor_alone_is_not_flagged(base):
    floor = {"found": True, "used": "floor", "disagreement_px": 2.1, "disagreement_deg": None, "bow_px": 0.0,
             "residual_px": 1.6}
    q = _quality(base, calibration=floor)
    assert q.status == "ok"
    [check] = [c for c in q.to_dict(full=True)["checks"] if c["name"] == "calibration"]
    assert check["passed"] is True
    assert "calibration" in _flags(_quality(base, calibration={**floor, "disagreement_px": 3.5}))


def test_a_large_stderr_is_a_note_not_a_flag(base):
    """A stderr beyond its target says the number is imprecise, not that it is wrong: a note, and the
    status stays ok (CONTRACT: imprecise is reported apart from suspect)."""
    inp = base.inputs()
    se = {**run_stderrs(inp), "theta_s_deg_stderr": 1.0}
    q = run_quality(QualityInputs.from_meta(inp, base.meta, stderrs=se))
    d = q.to_dict()
    assert _flags(q) == set() and q.status == "ok"
    assert [n["name"] for n in d["notes"]] == ["stderr_large"] and "theta_s_deg" in d["notes"][0]["message"]


def test_variable_runs_have_no_h_check():
    r = noisy_run(mode="variable", F=2.0, h0=20.0, ppc=20.0, seed=3)
    q = _quality(r)
    assert "h_vs_feed" not in {c["name"] for c in q.to_dict(full=True)["checks"]}
    assert q.status == "ok", q.to_dict()["flags"]


def test_a_coarse_pipeline_s_own_skips_are_not_dropped_frames(base):
    """`quick` measures every 10th frame away from t0 and the transition: those gaps are the
    pipeline's, not the camera's, and the checks that need every frame do not judge them."""
    t = base.series["t_video_s"] - base.tr["t0_video_s"]
    n = t.size
    full = (np.abs(t) < 1.0) | (np.abs(t - base.tr["t_c_s"]) < 1.5)
    keep = full | (np.arange(n) % 10 == 0)
    s = {k: v[keep] for k, v in base.series.items()}
    flags = _flags(_quality(base, **s))
    assert not flags & {"dropped_frames", "avalanche_count"}, flags


def test_the_catalog_keeps_imprecise_runs_ok_and_finds_them_by_their_notes():
    """`quality_notes` is a catalog column: `--where` finds the imprecise runs, and `quality == "ok"` keeps them."""
    from heaparchive.archive.catalog import row
    from heaparchive.archive.query import compile_where

    note = {"name": "stderr_large", "value": 1.3, "threshold": 1.0, "message": "theta_s_deg stderr 1 exceeds 0.75"}
    info = {"run_id": "r1", "metadata": {"feed": {"mode": "fixed"}}, "video": {}, "ingest": {}, "provenance": {},
            "summary": {"quality": {"status": "ok", "flags": [], "notes": [note]}}}
    r = row(info)
    assert r["quality"] == "ok" and r["quality_flags"] == [] and r["quality_notes"] == ["stderr_large"]
    assert compile_where('quality == "ok" and "stderr_large" in quality_notes')(r)
    assert not compile_where('"stderr_large" in quality_flags')(r)
