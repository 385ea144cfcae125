"""The studies' shared errors: `accuracy.errors` under the study keys, signed."""

from __future__ import annotations

import pytest

from heaparchive.study import accuracy
from heaparchive.study.runner import ERROR_KEYS, TARGETS, scene_errors

TRUTH = {"mode": "fixed", "regime": "intermittent", "X_c_cm": 10.0, "t_c_s": 14.0, "theta_s_deg": 33.5,
         "F_in_cm2_s": 2.0, "h_cm": 1.5}


def test_signed_errors_under_the_study_keys():
    found = {**TRUTH, "X_c_cm": 9.5, "t_c_s": 14.5, "theta_s_deg": 33.0, "F_in_cm2_s": 2.1, "h_cm": 1.4}
    e = scene_errors(found, TRUTH, h=True)
    assert list(e) == [*ERROR_KEYS, "regime_ok", "h_err_cm"]
    assert e["X_c_rel_err"] == pytest.approx(-0.05) and e["t_c_err_s"] == pytest.approx(0.5)
    assert e["theta_s_err_deg"] == pytest.approx(-0.5) and e["F_in_rel_err"] == pytest.approx(0.05)
    assert e["h_err_cm"] == pytest.approx(0.1) and e["regime_ok"] is True
    assert "h_err_cm" not in scene_errors(found, TRUTH)


def test_nothing_to_compare():
    continuous = {**TRUTH, "regime": "continuous", "X_c_cm": None, "t_c_s": None, "theta_s_deg": None}
    e = scene_errors({**continuous, "theta_s_deg": float("nan")}, continuous)
    assert e["X_c_rel_err"] is None and e["t_c_err_s"] is None and e["theta_s_err_deg"] is None
    assert e["F_in_rel_err"] == 0.0 and e["regime_ok"] is True
    missed = scene_errors(continuous, TRUTH)
    assert missed["regime_ok"] is False and missed["X_c_rel_err"] is None
    assert scene_errors(None, None, h=True) == {**{k: None for k in ERROR_KEYS}, "regime_ok": False}


def test_targets_are_the_accuracy_targets():
    assert TARGETS == {"X_c_rel_err": 0.03, "t_c_err_s": 0.5, "theta_s_err_deg": 0.75, "F_in_rel_err": 0.02}
    assert accuracy.TARGETS["h_cm"] == 0.2 and accuracy.QUICK_TARGETS == {"X_c_rel": 0.05, "t_c_s": 1.0}
