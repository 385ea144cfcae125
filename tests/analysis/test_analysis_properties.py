"""Property tests (hypothesis): invariances, stability on awkward inputs, known-P recovery.

Examples are derandomized (fixed per test), so the statistical tolerances below
cannot flake between runs; max_examples is kept modest for speed.
"""

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from heaparchive.analysis import fits
from heaparchive.analysis.compare import compare, format_table
from heaparchive.analysis.fits import FixedRun
from heaparchive.errors import AnalysisError

from _analysis_helpers import assert_finite_tree, campaign, dumps_strict, fixed_row, variable_row

PROP = settings(max_examples=25, deadline=None, derandomize=True,
                suppress_health_check=[HealthCheck.too_slow])

H_LADDER = [1.0, 1.5, 2.0, 3.0, 5.0, 7.0, 10.0, 15.0]
F_LADDER = [0.3 * 1.6 ** k for k in range(6)]  # 0.3 .. 3.1 cm^2/s, 60 % apart

campaign_args = st.fixed_dictionaries({
    "P": st.floats(1.5, 6.0),
    "fluxes": st.lists(st.sampled_from(F_LADDER), min_size=1, max_size=3, unique=True),
    "hs": st.lists(st.sampled_from(H_LADDER), min_size=3, max_size=5, unique=True).map(sorted),
    "seed": st.integers(0, 2 ** 31 - 1),
    "hc_frac": st.lists(st.floats(0.0, 1.0), min_size=1, max_size=2),
})


def make_campaign(args, **kw):
    hs = args["hs"]
    hc = [hs[0] + f * (hs[-1] - hs[0]) for f in args["hc_frac"]]
    return campaign(args["P"], args["fluxes"], hs, seed=args["seed"], h_c_variable=hc, **kw)


# --------------------------------------------------------------------------- known P


@PROP
@given(args=campaign_args)
def test_synthetic_known_P_predicts_variable_runs(args):
    """Fixed-h X_c = P F sqrt(h) with 2 % noise at 3-5 h per flux; variable-h runs whose
    true X_c solves X = P F sqrt(h0 - X tan): X_c within 5 %, t_c within 10 %."""
    rows, truth = make_campaign(args, noise=0.02)
    res = compare(rows, length_cm=None)
    dumps_strict(res)
    assert res["overall"]["P_s_cm1_5"] == pytest.approx(args["P"], rel=0.05)
    assert len(res["groups"]) == len(args["fluxes"])
    for g in res["groups"]:
        assert g["P_s_cm1_5"] == pytest.approx(args["P"], rel=0.05)
    for p in res["predictions"]:
        X_true, t_true, _ = truth[p["run_id"]]
        assert p["X_c_pred_cm"] == pytest.approx(X_true, rel=0.05)
        assert p["X_c_pred_P_cm"] == pytest.approx(X_true, rel=0.05)
        assert p["t_c_pred_s"] == pytest.approx(t_true, rel=0.10)
        assert p["t_c_pred_triangular_s"] == pytest.approx(t_true, rel=0.10)


# --------------------------------------------------------------------------- invariances


@PROP
@given(args=campaign_args, data=st.data())
def test_invariant_to_run_order(args, data):
    rows, _ = make_campaign(args, noise=0.05)
    rows.append(fixed_row("cens", args["fluxes"][0], 12.0, regime="continuous", X_min=3.0))
    rows.append(fixed_row("unprocessed", None, 3.0))
    rows.append(variable_row("v-unprocessed", 1.0, None))
    perm = data.draw(st.permutations(rows))
    assert dumps_strict(compare(perm)) == dumps_strict(compare(rows))


def _scale_rows(rows, L, T):
    """Lengths multiplied by L and times by T (fluxes by L^2/T)."""
    out = []
    for r in rows:
        s = dict(r)
        for k in ("h_cm", "h0_cm", "X_c_cm", "X_c_min_cm"):
            if s[k] is not None:
                s[k] = s[k] * L
        if s["t_c_s"] is not None:
            s["t_c_s"] = s["t_c_s"] * T
        s["F_in_cm2_s"] = s["F_in_cm2_s"] * L * L / T
        out.append(s)
    return out


@PROP
@given(args=campaign_args, units=st.sampled_from([(10.0, 1.0), (10.0, 1 / 60), (0.01, 1e3)]))
def test_invariant_to_units(args, units):
    """mm instead of cm (and minutes or ms instead of s): the same physics after conversion.
    P scales as T / L^1.5, a as 1/L, the line's slope as T/L."""
    L, T = units
    rows, _ = make_campaign(args, noise=0.05)
    a = compare(rows, length_cm=28.0)
    b = compare(_scale_rows(rows, L, T), length_cm=28.0 * L)
    rel = 1e-9
    assert b["overall"]["P_s_cm1_5"] == pytest.approx(a["overall"]["P_s_cm1_5"] * T / L ** 1.5, rel=rel)
    assert b["overall"]["P_stderr"] == pytest.approx(a["overall"]["P_stderr"] * T / L ** 1.5, rel=1e-6)
    assert len(a["groups"]) == len(b["groups"])
    for ga, gb in zip(a["groups"], b["groups"]):
        assert gb["fixed_runs"] == ga["fixed_runs"]
        assert gb["P_s_cm1_5"] == pytest.approx(ga["P_s_cm1_5"] * T / L ** 1.5, rel=rel)
        assert gb["a_cm-1"] == pytest.approx(ga["a_cm-1"] / L, rel=rel)
        assert gb["tc_slope_s_cm"] == pytest.approx(ga["tc_slope_s_cm"] * T / L, rel=1e-7)
    for pa, pb in zip(a["predictions"], b["predictions"]):
        assert pa["run_id"] == pb["run_id"]
        for k, f in (("X_c_pred_cm", L), ("X_c_pred_P_cm", L), ("t_c_pred_s", T),
                     ("X_c_pred_err_cm", L), ("t_c_pred_err_s", T)):
            if pa[k] is None:
                assert pb[k] is None
            else:
                assert pb[k] == pytest.approx(pa[k] * f, rel=1e-6)
        if pa["X_c_rel_err"] is not None:
            assert pb["X_c_rel_err"] == pytest.approx(pa["X_c_rel_err"], rel=1e-6, abs=1e-9)


# --------------------------------------------------------------------------- stability


def log_floats(lo, hi):
    return st.floats(math.log10(lo), math.log10(hi)).map(lambda e: 10.0 ** e)


awkward_run = st.fixed_dictionaries({
    "F": log_floats(1e-4, 1e3),
    "h": st.one_of(st.just(1e-6), st.just(2.0), log_floats(1e-6, 30.0)),
    "noise": st.floats(-0.5, 0.5),
    "with_t": st.booleans(),
    "censored": st.booleans(),
})


@PROP
@given(runs=st.lists(awkward_run, min_size=0, max_size=6),
       variable=st.lists(st.tuples(log_floats(1e-4, 1e3), log_floats(1e-6, 100.0),
                                   st.one_of(st.none(), st.floats(1.0, 80.0))), max_size=3),
       P=st.floats(0.5, 10.0),
       length=st.one_of(st.none(), st.just(28.0)),
       uncertainty=st.sampled_from(["delta", "bootstrap"]))
def test_awkward_inputs_never_nan(runs, variable, P, length, uncertainty):
    """Two runs, equal h, h ~ 1e-6 cm, F from 1e-4 to 1e3, 50 % noise, censored runs:
    compare() never raises and never emits NaN/inf; the array fits either give
    finite numbers or raise AnalysisError."""
    rows = []
    for i, r in enumerate(runs):
        X = P * r["F"] * math.sqrt(r["h"]) * (1 + r["noise"])
        if r["censored"]:
            rows.append(fixed_row(f"f{i}", r["F"], r["h"], regime="continuous", X_min=X))
        else:
            t = X * X * 0.66 / (2 * r["F"]) if r["with_t"] else None
            rows.append(fixed_row(f"f{i}", r["F"], r["h"], X, t))
    for j, (F, h0, th) in enumerate(variable):
        rows.append(variable_row(f"v{j}", F, h0, None, None, theta=th))
    res = compare(rows, length_cm=length, uncertainty=uncertainty, n_boot=50)
    dumps_strict(res)
    assert_finite_tree(res)
    format_table(res)
    pts = [r for r in rows if r["mode"] == "fixed" and r["X_c_cm"] is not None]
    for fn in (lambda: fits.fit_P([r["F_in_cm2_s"] for r in pts], [r["h_cm"] for r in pts],
                                  [r["X_c_cm"] for r in pts]),
               lambda: fits.fit_quadratic([r["h_cm"] for r in pts], [r["X_c_cm"] for r in pts]),
               lambda: fits.fit_tc_line([r["h_cm"] for r in pts if r["t_c_s"]],
                                        [r["t_c_s"] for r in pts if r["t_c_s"]])):
        try:
            out = fn()
        except AnalysisError as exc:
            assert str(exc)
            continue
        for v in vars(out).values():
            if isinstance(v, float):
                assert math.isfinite(v)
            if isinstance(v, tuple):
                assert all(math.isfinite(x) for x in np.ravel(np.asarray(v, dtype=float)))


@PROP
@given(h=log_floats(1e-6, 30.0), F=log_floats(1e-4, 1e3), P=st.floats(0.5, 10.0),
       noise=st.lists(st.floats(-0.3, 0.3), min_size=2, max_size=2))
def test_two_runs_equal_h(h, F, P, noise):
    """Two runs at the same h: P and a are fine, the t_c(h) line is refused cleanly."""
    runs = [FixedRun(f"r{i}", F, h, P * F * math.sqrt(h) * (1 + e), 1.0 + i, 33.5)
            for i, e in enumerate(noise)]
    res = fits.fit_groups(runs)
    g = res.groups[0]
    assert math.isfinite(g.P.P_s_cm1_5) and math.isfinite(g.P.P_stderr)
    assert math.isfinite(g.quad.a_cm_1) and math.isfinite(g.quad.a_stderr)
    assert g.tc_line is None and any("same h" in n for n in g.notes)
    out = compare([fixed_row(r.run_id, r.F_in_cm2_s, r.h_cm, r.X_c_cm, r.t_c_s) for r in runs]
                  + [variable_row("v", F, h * 10)])
    dumps_strict(out)


@PROP
@given(P=st.floats(1.0, 8.0), F=log_floats(1e-4, 1e3), h=log_floats(1e-6, 30.0))
def test_noiseless_runs_give_exact_P(P, F, h):
    runs = [FixedRun(f"r{i}", F * (1 + 0.01 * i), h * (1 + i), P * F * (1 + 0.01 * i) * math.sqrt(h * (1 + i)))
            for i in range(3)]
    f = fits.fit_P_runs(runs)
    assert f.P_s_cm1_5 == pytest.approx(P, rel=1e-12)
    assert f.P_stderr == pytest.approx(0.0, abs=1e-12 * P)
