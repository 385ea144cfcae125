"""compare(): the contract's `compare --json` keys, row handling, table."""

import json
import math

import numpy as np
import pytest

from heaparchive.analysis.compare import compare, format_table, parse_rows
from heaparchive.errors import InputError

from _analysis_helpers import assert_finite_tree, campaign, dumps_strict, fixed_row, variable_row

CONTRACT_GROUP_KEYS = {"F_in_cm2_s", "fixed_runs", "P_s_cm1_5", "P_stderr"}
BRIEF_GROUP_KEYS = {"a_cm-1", "a_stderr", "tc_intercept_s", "tc_slope_s_cm", "censored_runs"}
CONTRACT_PRED_KEYS = {"run_id", "h0_cm", "F_in_cm2_s", "X_c_pred_cm", "X_c_meas_cm", "t_c_pred_s",
                      "t_c_meas_s"}
BRIEF_PRED_KEYS = {"X_c_pred_err_cm", "X_c_rel_err", "t_c_pred_err_s", "t_c_rel_err",
                   "group_F_in_cm2_s", "reason"}


def test_contract_keys_and_strict_json():
    rows, truth = campaign(3.3, [0.75, 2.43], [1.5, 3.0, 6.0, 10.0], seed=2)
    rows.append(fixed_row("cens", 0.75, 15.0, regime="continuous", X_min=4.0))
    res = compare(rows)
    text = dumps_strict(res)
    assert json.loads(text) == res
    assert_finite_tree(res)
    assert set(res) >= {"groups", "predictions", "overall"}
    assert len(res["groups"]) == 2
    for g in res["groups"]:
        assert CONTRACT_GROUP_KEYS | BRIEF_GROUP_KEYS <= set(g)
    for p in res["predictions"]:
        assert CONTRACT_PRED_KEYS | BRIEF_PRED_KEYS <= set(p)
        assert p["reason"] is None  # everything predicted and measured
    assert {"P_s_cm1_5", "P_stderr", "n_runs"} <= set(res["overall"])
    assert res["overall"]["n_runs"] == 8
    assert res["groups"][0]["censored_runs"][0]["run_id"] == "cens"
    assert res["groups"][0]["censored_runs"][0]["consistent"] is True
    assert res["overall"]["n_fixed_censored"] == 1
    # censored run excluded from the fit
    assert "cens" not in res["groups"][0]["fixed_runs"]
    res_no = compare([r for r in rows if r["run_id"] != "cens"])
    assert res_no["groups"][0]["P_s_cm1_5"] == res["groups"][0]["P_s_cm1_5"]
    # ... but the predictions of its group use the censored P, and say so; the other group's are unchanged
    by, by_no = ({p["run_id"]: p for p in r["predictions"]} for r in (res, res_no))
    assert by["var-0-0"]["P_source"] == "censored" and by_no["var-0-0"]["P_source"] == "transitions"
    assert by["var-0-0"]["P_used_s_cm1_5"] == res["groups"][0]["P_censored_s_cm1_5"]
    assert by_no["var-0-0"]["P_used_s_cm1_5"] == res["groups"][0]["P_s_cm1_5"]
    assert by["var-1-0"] == by_no["var-1-0"]


def test_synthetic_campaign_predictions_within_tolerance():
    rows, truth = campaign(3.3, [0.42, 0.75, 1.7, 2.43], [1.5, 3.0, 5.0, 10.0, 15.0],
                           h_c_variable=[2.0, 6.0, 12.0], seed=11)
    res = compare(rows, length_cm=None)
    assert res["overall"]["P_s_cm1_5"] == pytest.approx(3.3, rel=0.02)
    assert len(res["predictions"]) == len(truth)
    for p in res["predictions"]:
        X_true, t_true, h0 = truth[p["run_id"]]
        assert p["X_c_pred_cm"] == pytest.approx(X_true, rel=0.05)
        assert p["t_c_pred_s"] == pytest.approx(t_true, rel=0.10)
        assert p["X_c_pred_P_cm"] == pytest.approx(X_true, rel=0.05)
        assert abs(p["X_c_rel_err"]) < 0.05 and abs(p["t_c_rel_err"]) < 0.10


def test_unprocessed_and_bad_rows_are_skipped_with_notes():
    rows, _ = campaign(3.3, [1.0], [2.0, 4.0, 8.0], seed=1)
    rows += [
        {"run_id": "blank", "mode": "fixed", "F_in_cm2_s": None, "h_cm": None, "h0_cm": None,
         "X_c_cm": None, "t_c_s": None, "theta_s_deg": None, "regime": None, "X_c_min_cm": None},
        fixed_row("nanF", float("nan"), 2.0, 5.0),
        fixed_row("zeroF", 0.0, 2.0, 5.0),
        fixed_row("noX", 1.0, 2.0, None),
        fixed_row("cont-no-bound", 1.0, 2.0, regime="continuous"),
        fixed_row("weird", 1.0, 2.0, 5.0, regime="stationary"),
        variable_row("noh0", 1.0, None),
        {"run_id": "nomode", "F_in_cm2_s": 1.0},
        {"mode": "fixed"},
        variable_row("var-unmeasured", 1.0, 12.0, None, None),
    ]
    res = compare(rows)
    dumps_strict(res)
    notes = "\n".join(res["notes"])
    for rid in ("blank", "nanF", "zeroF", "noX", "cont-no-bound", "weird", "noh0", "nomode"):
        assert f"run {rid}:" in notes
    assert "no run_id" in notes
    ids = {p["run_id"] for p in res["predictions"]}
    assert "var-unmeasured" in ids
    p = next(p for p in res["predictions"] if p["run_id"] == "var-unmeasured")
    assert p["X_c_pred_cm"] is not None and p["X_c_meas_cm"] is None and p["X_c_rel_err"] is None
    assert "X_c_meas: not measured" in p["reason"]


def test_no_group_and_open_end_reasons():
    rows, _ = campaign(3.3, [1.0], [2.0, 4.0, 8.0], seed=1)
    rows += [variable_row("far-flux", 5.0, 20.0), variable_row("too-long", 1.0, 150.0)]
    res = compare(rows, length_cm=28.0)
    by = {p["run_id"]: p for p in res["predictions"]}
    assert by["far-flux"]["X_c_pred_cm"] is None and by["far-flux"]["group_F_in_cm2_s"] is None
    assert "no fixed-h group" in by["far-flux"]["reason"]
    assert by["too-long"]["X_c_pred_cm"] is None and "open end" in by["too-long"]["reason"]


def test_empty_and_all_censored_inputs():
    for rows in ([], [fixed_row("c", 1.0, 5.0, regime="continuous", X_min=10.0)],
                 [variable_row("v", 1.0, 20.0)]):
        res = compare(rows)
        dumps_strict(res)
        assert res["groups"] == [] and res["overall"]["P_s_cm1_5"] is None
        assert res["overall"]["n_runs"] == 0
        assert res["notes"]
        format_table(res)


def test_single_fixed_run_gives_values_and_none_stderrs():
    rows = [fixed_row("f", 1.0, 4.0, 6.6, 14.0), variable_row("v", 1.0, 15.0, 9.0, 40.0)]
    res = compare(rows)
    dumps_strict(res)
    g = res["groups"][0]
    assert g["P_stderr"] is None and g["a_stderr"] is None and g["tc_slope_s_cm"] is None
    p = res["predictions"][0]
    assert p["X_c_pred_cm"] is not None and p["X_c_pred_err_cm"] is None
    assert p["t_c_pred_s"] is None
    assert "X_c_pred stderr" in p["reason"] and "t_c_pred" in p["reason"]


def test_bad_arguments():
    with pytest.raises(InputError):
        compare([], flux_tol=-1)
    with pytest.raises(InputError):
        compare([], length_cm=0)
    with pytest.raises(InputError):
        compare([], weighting="magic")
    with pytest.raises(InputError):
        compare([], uncertainty="bootstrap", n_boot=0)
    with pytest.raises(InputError, match="duplicate"):
        compare([fixed_row("a", 1.0, 2.0, 3.0), fixed_row("a", 1.0, 3.0, 3.0)])


def test_bootstrap_compare_is_finite_and_reproducible():
    rows, _ = campaign(3.3, [0.75, 2.43], [1.5, 3.0, 6.0, 10.0], seed=2)
    a = compare(rows, uncertainty="bootstrap", n_boot=200, seed=3)
    b = compare(list(reversed(rows)), uncertainty="bootstrap", n_boot=200, seed=3)
    assert dumps_strict(a) == dumps_strict(b)
    d = compare(rows)
    for pa, pd in zip(a["predictions"], d["predictions"]):
        assert pa["X_c_pred_err_cm"] == pytest.approx(pd["X_c_pred_err_cm"], rel=0.3)


def test_format_table():
    rows, _ = campaign(3.3, [0.75, 2.43], [1.5, 3.0, 6.0, 10.0], seed=2)
    rows.append(variable_row("far-flux", 5.0, 20.0))
    res = compare(rows)
    text = format_table(res)
    assert isinstance(text, str) and text.endswith("\n")
    for p in res["predictions"]:
        assert p["run_id"] in text
    assert "Overall: P =" in text and "no fixed-h group" in text
    lines = text.splitlines()
    # the group table is fixed width: header and rows have the same length
    i = lines.index(next(line for line in lines if line.startswith("-")))
    assert len({len(lines[i - 1]), len(lines[i])}) == 1


def test_parse_rows_regimes():
    fixed, var, notes = parse_rows([
        fixed_row("a", 1.0, 2.0, 3.0),
        fixed_row("b", 1.0, 2.0, regime="continuous", X_min=5.0),
        fixed_row("c", 1.0, 2.0, regime=None, X_min=5.0),
        variable_row("v", 1.0, 20.0, regime="continuous", X_min=20.0),
    ])
    assert [r.censored for r in fixed] == [False, True, True]
    assert var[0].censored and var[0].X_c_min_cm == 20.0
    assert notes == []


def _with(rows, **cols):
    return [{**r, **cols} for r in rows]


def test_spread_stderr_intervals_and_tc_ratio_keys():
    # seed 4: seed 3's draws hold a run at +3.3 spreads, which the outlier screen now (rightly, at its stated
    # rate) leaves out, making its group's P_sd exactly 2 P_sem
    rows, truth = campaign(3.27, [0.75, 2.43], [1.5, 3.0, 6.0, 10.0, 15.0], noise=0.2, seed=4)
    for r in rows:  # a heap that is not triangular: measured t_c 1.5 x the mass-conservation value
        if r["mode"] == "variable":
            r["t_c_s"] *= 1.5
    res = compare(rows, length_cm=None)
    for g in res["groups"]:
        assert g["P_stderr"] == g["P_sem"] and g["P_sd"] > 2 * g["P_sem"]
        assert g["P_censored_s_cm1_5"] == pytest.approx(g["P_s_cm1_5"], rel=1e-6)  # no bounds: the mean
    for p in res["predictions"]:
        assert p["flux_scaling"] == "per-flux" and p["prediction_level"] == 0.95
        assert p["X_c_pred_lo_cm"] < p["X_c_pred_cm"] < p["X_c_pred_hi_cm"]
        assert p["t_c_pred_lo_s"] < p["t_c_pred_s"] < p["t_c_pred_hi_s"]
        assert p["tc_ratio"] == pytest.approx(1.5, rel=1e-9)
    text = format_table(res)
    assert "spread sd" in text and "sem" in text and "tc_ratio" in text
    assert "new run" in text and "fix-0-0" in text  # the runs used are listed
    assert "± 0.65" not in text  # the paper's spread is not shown as a stderr


def test_censored_runs_enter_a_censored_likelihood():
    rng = np.random.default_rng(8)
    rows = []
    for j in range(40):
        h = float(rng.uniform(2, 20))
        X = 3.27 * 1.7 * math.sqrt(h) * (1 + 0.2 * rng.standard_normal())
        rows.append(fixed_row(f"f{j}", 1.7, h, X, X * X * 0.662 / 3.4) if X < 14 else
                    fixed_row(f"f{j}", 1.7, h, regime="continuous", X_min=14.0))
    res = compare(rows, length_cm=None)
    g, s = res["groups"][0], res["setups"][0]
    assert g["n_censored_used"] == g["n_censored"] > 3
    assert g["P_censored_s_cm1_5"] > g["P_s_cm1_5"]  # the bounds pull P up
    assert s["P_censored_s_cm1_5"] == pytest.approx(g["P_censored_s_cm1_5"], rel=1e-9)
    assert res["overall"]["P_censored_s_cm1_5"] == s["P_censored_s_cm1_5"]


def test_setups_are_not_pooled_and_constants_come_from_the_metadata():
    sand, _ = campaign(3.27, [0.75, 2.43], [1.5, 3.0, 6.0, 10.0], seed=1)
    beads, _ = campaign(2.0, [0.75, 2.43], [1.5, 3.0, 6.0, 10.0], seed=2)
    rows = (_with(sand, material="sand", cell_width_mm=12.0, grain_diameter_mm=0.1)
            + [{**r, "run_id": "b-" + r["run_id"]} for r in _with(beads, material="beads", cell_width_mm=6.0,
                                                                   grain_diameter_mm=0.2)])
    res = compare(rows)
    assert res["overall"]["P_s_cm1_5"] is None and "no pooled P" in " ".join(res["notes"])
    by = {s["material"]: s for s in res["setups"]}
    assert by["sand"]["P_s_cm1_5"] == pytest.approx(3.27, rel=0.03)
    assert by["beads"]["P_s_cm1_5"] == pytest.approx(2.0, rel=0.03)
    assert by["sand"]["w_source"] == "metadata" and by["sand"]["delta_stop_cm"] == pytest.approx(0.15)
    assert by["sand"]["P_table1_s_cm1_5"] == pytest.approx(3.3228, abs=1e-3)
    assert by["beads"]["w_cm"] == 0.6 and by["beads"]["delta_stop_cm"] == pytest.approx(0.3)
    G = by["sand"]["P_s_cm1_5"] * math.sqrt(2 * 981) / (3 * 1.2 * math.sin(math.radians(33.5)))
    assert by["sand"]["alpha_over_mu_w_delta_stop2_cm_2"] == pytest.approx(G, rel=1e-9)
    assert by["sand"]["exponents"]["a_is_1"] and by["sand"]["exponents"]["b_is_half"]
    assert len(res["groups"]) == 4 and {g["material"] for g in res["groups"]} == {"sand", "beads"}
    for p in res["predictions"]:  # each variable run from its own setup's group
        assert abs(p["X_c_rel_err"]) < 0.05


def test_row_stderrs_are_used_and_reported():
    rows, _ = campaign(3.27, [1.0], [2.0, 4.0, 8.0, 12.0], noise=0.1, seed=4)
    rows = [{**r, "X_c_cm_stderr": 0.02 * (r["X_c_cm"] or 0)} if r["mode"] == "fixed" else r for r in rows]
    res = compare(rows)
    g = res["groups"][0]
    assert g["P_stderr_weighted"] is True
    assert all(r["X_c_cm_stderr"] is not None for r in g["runs"])


def test_t_c_interval_is_open_above_when_its_upper_crossing_lies_beyond_the_open_end():
    rows, _ = campaign(3.27, [2.43], [1.5, 2.5, 4.0], noise=0.2, seed=5)
    rows.append(variable_row("v", 2.43, 23.5))
    p = next(p for p in compare(rows, length_cm=28.0)["predictions"] if p["run_id"] == "v")
    assert p["t_c_pred_lo_s"] is not None and p["t_c_pred_hi_s"] is None
    assert "t_c_pred interval: open above" in p["reason"]
    q = next(p for p in compare(rows, length_cm=None)["predictions"] if p["run_id"] == "v")
    assert q["t_c_pred_lo_s"] == p["t_c_pred_lo_s"] and q["t_c_pred_hi_s"] > q["t_c_pred_s"]


def test_theta_s_uncertainty_widens_the_intervals():
    rows, _ = campaign(3.27, [2.43], [1.5, 2.5, 4.0, 6.0], noise=0.2, seed=5)
    rows.append(variable_row("v", 2.43, 23.5))
    exact = next(p for p in compare(rows, length_cm=None)["predictions"] if p["run_id"] == "v")
    assert exact["theta_s_sd_used_deg"] == 0.0  # the fixed runs' theta_s are all alike here
    rows[-1]["theta_s_deg_stderr"] = 2.0
    wide = next(p for p in compare(rows, length_cm=None)["predictions"] if p["run_id"] == "v")
    assert wide["theta_s_sd_used_deg"] == 2.0
    for lo, hi in (("X_c_pred_lo_cm", "X_c_pred_hi_cm"), ("t_c_pred_lo_s", "t_c_pred_hi_s")):
        assert wide[hi] - wide[lo] > exact[hi] - exact[lo]
    assert wide["X_c_pred_cm"] == exact["X_c_pred_cm"]


def test_P_sd_carries_its_chi_square_interval_and_c4_correction():
    rows, _ = campaign(3.27, [0.75], [1.5, 3.0, 6.0, 10.0, 15.0], noise=0.2, seed=3)
    res = compare(rows)
    g, o = res["groups"][0], res["overall"]
    assert g["P_sd_lo"] < g["P_sd"] < g["P_sd_unbiased"] < g["P_sd_hi"]
    assert o["P_sd_lo"] == res["setups"][0]["P_sd_lo"] and o["P_sd_hi"] is not None
