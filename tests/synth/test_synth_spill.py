"""The scene past the open end (`SceneParams.spill_s`): the toe held at the lip, the heap spilling, sand leaving
the cell; the truth's t_outlet_s and the regime before it unchanged by the spill (truth only, no video)."""

from __future__ import annotations

import numpy as np
import pytest

from heaparchive.errors import InputError
from heaparchive.synth import SceneParams, simulate

SHORT = dict(length_cm=12.0, F_cm2_s=2.68, h_cm=1.0, width_px=320, height_px=240, fps=15, seed=5)


def _series(doc):
    return {k: np.array([np.nan if v is None else v for v in vals], float) for k, vals in doc["series"].items()}


@pytest.fixture(scope="module")
def spill_and_frozen():
    return simulate(**SHORT, spill_s=12.0), simulate(**SHORT, stop_at_open_end=False, duration_s=1.0 + 17.57 + 12.0)


def test_spill_keeps_the_toe_at_the_lip_and_lets_sand_leave(spill_and_frozen):
    doc, _ = spill_and_frozen
    sm, s = doc["summary"], _series(doc)
    t_out = sm["t_outlet_s"]
    assert t_out is not None and t_out == sm["t_open_s"]
    assert s["t"][-1] == pytest.approx(t_out + 12.0, abs=0.1)  # filmed spill_s past the open end
    past = s["t"] > t_out + 0.05
    assert np.all(s["X"][past] == 12.0)
    F = sm["F_in_cm2_s"]
    # the area no longer measures F: far below F t, and it falls at each spill
    assert np.all(s["area"][past] <= F * s["t"][past] + 1e-6)
    assert s["area"][-1] < F * s["t"][-1] - 0.8 * F * 12.0  # most of what came in 12 s has left
    assert np.sum(np.diff(s["area"][past]) < -0.05) >= 5
    # the apex follows the spill's sawtooth, and the fixed rig keeps following the apex
    assert np.ptp(s["apex"][past]) > 0.3
    assert s["container_cm"][-1] > s["container_cm"][np.flatnonzero(past)[0]]


def test_the_regime_before_the_outlet_is_the_frozen_scenes(spill_and_frozen):
    spill, frozen = spill_and_frozen
    a, b = spill["summary"], frozen["summary"]
    for k in ("X_c_cm", "t_c_s", "theta_s_deg", "n_avalanches", "h_cm", "t_outlet_s", "regime"):
        assert a[k] == b[k], k
    sa, sb = _series(spill), _series(frozen)
    n = min(sa["t"].size, sb["t"].size)
    before = sa["t"][:n] <= a["t_outlet_s"]
    for k in ("area", "X", "theta", "apex", "h"):
        assert np.allclose(sa[k][:n][before], sb[k][:n][before], equal_nan=True), k
    # frozen: the heap stands still past the open end
    past = sb["t"] > b["t_outlet_s"] + 0.05
    assert np.ptp(sb["area"][past]) < 1e-6


def test_spill_is_refused_with_a_duration_and_off_by_default():
    with pytest.raises(InputError, match="spill_s"):
        SceneParams(spill_s=5.0, duration_s=30.0)
    with pytest.raises(InputError, match="spill_s"):
        SceneParams(spill_s=-1.0)
    assert SceneParams().spill_s == 0.0
