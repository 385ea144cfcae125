"""Fits over fixed-h runs: estimators against closed forms, degenerate inputs, censoring."""

import math

import numpy as np
import pytest
from scipy import stats

from heaparchive.analysis import fits
from heaparchive.analysis.fits import FixedRun
from heaparchive.errors import AnalysisError, InputError

TAN = math.tan(math.radians(33.5))


def runs_for(P, F, hs, noise=None, seed=0, theta=33.5):
    rng = np.random.default_rng(seed)
    out = []
    for j, h in enumerate(hs):
        X = P * F * math.sqrt(h) * (1 if noise is None else 1 + noise * rng.standard_normal())
        out.append(FixedRun(f"r{F}-{j}", F, h, X, X * X * TAN / (2 * F), theta))
    return out


# --------------------------------------------------------------------------- P


def test_fit_P_exact_data():
    rs = runs_for(3.3, 1.2, [1, 2, 5, 10]) + runs_for(3.3, 0.5, [3, 7])
    for w in fits.WEIGHTINGS:
        f = fits.fit_P_runs(rs, weighting=w)
        assert f.P_s_cm1_5 == pytest.approx(3.3, rel=1e-12)
        assert f.P_stderr == pytest.approx(0.0, abs=1e-12)
        assert f.n == 6
        assert max(abs(r) for r in f.residuals_cm) < 1e-12


def test_fit_P_relative_is_mean_of_ratios_uniform_is_ols():
    F = np.array([0.5, 1.0, 2.0, 2.5, 3.0])
    h = np.array([1.0, 4.0, 2.0, 9.0, 6.0])
    X = np.array([2.0, 6.1, 9.0, 26.0, 24.0])
    P_i = X / (F * np.sqrt(h))
    f = fits.fit_P(F, h, X)
    assert f.P_s_cm1_5 == pytest.approx(P_i.mean(), rel=1e-14)
    assert f.P_stderr == pytest.approx(P_i.std(ddof=1) / math.sqrt(5), rel=1e-12)
    np.testing.assert_allclose(f.P_per_run, P_i, rtol=1e-14)
    u = F * np.sqrt(h)
    g = fits.fit_P(F, h, X, weighting="uniform")
    k, res, *_ = np.linalg.lstsq(u[:, None], X, rcond=None)
    assert g.P_s_cm1_5 == pytest.approx(k[0], rel=1e-12)
    assert g.P_stderr == pytest.approx(math.sqrt(res[0] / 4 / np.sum(u * u)), rel=1e-10)


def test_one_run_has_no_stderr_not_nan():
    f = fits.fit_P([1.0], [2.0], [4.0])
    assert f.P_s_cm1_5 == pytest.approx(4 / math.sqrt(2))
    assert f.P_stderr is None
    q = fits.fit_quadratic([2.0], [4.0])
    assert q.a_cm_1 == pytest.approx(2.0 / 16.0)
    assert q.a_stderr is None and q.c_stderr is None


# --------------------------------------------------------------------------- quadratic


def test_quadratic_recovers_a_and_delta_stderr():
    a_true = 0.16
    h = np.array([1.5, 3.0, 6.0, 10.0])
    X = np.sqrt(h / a_true)
    q = fits.fit_quadratic(h, X)
    assert q.a_cm_1 == pytest.approx(a_true, rel=1e-12)
    assert q.a_stderr == pytest.approx(0.0, abs=1e-12)
    Xn = X * np.array([1.02, 0.99, 1.01, 0.97])
    q = fits.fit_quadratic(h, Xn)
    c = np.mean(Xn / np.sqrt(h))
    assert q.c_cm0_5 == pytest.approx(c, rel=1e-14)
    assert q.a_cm_1 == pytest.approx(1 / c ** 2, rel=1e-14)
    assert q.a_stderr == pytest.approx(2 * q.c_stderr / c ** 3, rel=1e-14)
    np.testing.assert_allclose(q.residuals_h_cm, h - q.a_cm_1 * Xn ** 2, rtol=1e-12, atol=1e-14)


# --------------------------------------------------------------------------- t_c line


def test_tc_line_uniform_matches_scipy_linregress():
    h = np.array([1.0, 2.5, 4.0, 7.0, 11.0])
    t = np.array([3.1, 6.9, 11.2, 19.0, 30.5])
    f = fits.fit_tc_line(h, t, weighting="uniform")
    ref = stats.linregress(h, t)
    assert f.slope_s_cm == pytest.approx(ref.slope, rel=1e-12)
    assert f.intercept_s == pytest.approx(ref.intercept, rel=1e-12)
    assert f.slope_stderr == pytest.approx(ref.stderr, rel=1e-10)
    assert f.intercept_stderr == pytest.approx(ref.intercept_stderr, rel=1e-10)
    # covariance against the textbook formula
    cov = np.array(f.cov)
    A = np.column_stack([np.ones_like(h), h])
    s2 = np.sum((t - A @ [f.intercept_s, f.slope_s_cm]) ** 2) / 3
    np.testing.assert_allclose(cov, s2 * np.linalg.inv(A.T @ A), rtol=1e-10)
    assert f.value_s(3.0) == pytest.approx(f.intercept_s + 3.0 * f.slope_s_cm, rel=1e-12)


def test_tc_line_relative_matches_weighted_normal_equations():
    h = np.array([1.0, 2.5, 4.0, 7.0, 11.0])
    t = np.array([3.1, 6.9, 11.2, 19.0, 30.5])
    f = fits.fit_tc_line(h, t)  # weights 1/h^2
    W = np.diag(1 / h ** 2)
    A = np.column_stack([np.ones_like(h), h])
    beta = np.linalg.solve(A.T @ W @ A, A.T @ W @ t)
    r = t - A @ beta
    s2 = r @ W @ r / 3
    cov = s2 * np.linalg.inv(A.T @ W @ A)
    assert f.intercept_s == pytest.approx(beta[0], rel=1e-10)
    assert f.slope_s_cm == pytest.approx(beta[1], rel=1e-10)
    np.testing.assert_allclose(np.array(f.cov), cov, rtol=1e-8)
    # variance of the line at h is (1, h) cov (1, h)^T
    for hh in (0.5, 3.0, 20.0):
        v = np.array([1.0, hh])
        assert f.value_var_s2(hh) == pytest.approx(v @ cov @ v, rel=1e-8)


def test_tc_line_two_points_exact_without_stderr():
    f = fits.fit_tc_line([1.0, 3.0], [2.0, 6.0])
    assert f.slope_s_cm == pytest.approx(2.0) and f.intercept_s == pytest.approx(0.0, abs=1e-12)
    assert f.slope_stderr is None and f.intercept_stderr is None and f.cov is None


@pytest.mark.parametrize("h,t,msg", [
    ([2.0], [4.0], "at least 2"),
    ([2.0, 2.0, 2.0], [4.0, 5.0, 6.0], "same h"),
    ([], [], "at least 2"),
    ([1.0, float("nan")], [1.0, 2.0], "NaN"),
    ([1.0, 2.0], [1.0, float("inf")], "NaN or inf"),
])
def test_tc_line_degenerate(h, t, msg):
    with pytest.raises(AnalysisError, match=msg):
        fits.fit_tc_line(h, t)


def test_tc_line_near_equal_h_is_finite():
    h = np.array([1e-6, 1e-6 * (1 + 1e-9), 1e-6 * (1 + 2e-9)])
    t = np.array([1.0, 1.1, 1.3])
    f = fits.fit_tc_line(h, t)
    for v in (f.intercept_s, f.slope_s_cm, f.intercept_stderr, f.slope_stderr):
        assert math.isfinite(v)


# --------------------------------------------------------------------------- degenerate inputs


@pytest.mark.parametrize("kw,msg", [
    (dict(F_in_cm2_s=0.0), "F_in_cm2_s must be > 0"),
    (dict(F_in_cm2_s=-1.0), "F_in_cm2_s must be > 0"),
    (dict(F_in_cm2_s=float("nan")), "not finite"),
    (dict(h_cm=0.0), "h_cm must be > 0"),
    (dict(X_c_cm=None), "X_c_cm is missing"),
    (dict(X_c_cm=float("nan")), "not finite"),
    (dict(theta_s_deg=95.0), "< 90"),
])
def test_fixed_run_validation(kw, msg):
    base = dict(run_id="a", F_in_cm2_s=1.0, h_cm=2.0, X_c_cm=3.0, t_c_s=4.0, theta_s_deg=33.5)
    with pytest.raises(AnalysisError, match=msg):
        FixedRun(**{**base, **kw})


def test_censored_run_validation():
    with pytest.raises(AnalysisError, match="X_c_min_cm"):
        FixedRun("c", 1.0, 2.0, censored=True)
    with pytest.raises(AnalysisError, match="censored"):
        FixedRun("c", 1.0, 2.0, X_c_cm=3.0, censored=True, X_c_min_cm=2.0)


def test_array_fits_refuse_bad_data():
    with pytest.raises(AnalysisError, match="no fixed-h runs"):
        fits.fit_P([], [], [])
    with pytest.raises(AnalysisError, match="> 0"):
        fits.fit_P([0.0, 1.0], [1.0, 1.0], [1.0, 1.0])
    with pytest.raises(AnalysisError, match="NaN"):
        fits.fit_P([1.0], [float("nan")], [1.0])
    with pytest.raises(AnalysisError, match="same length"):
        fits.fit_P([1.0, 2.0], [1.0], [1.0])
    with pytest.raises(InputError, match="weighting"):
        fits.fit_P([1.0], [1.0], [1.0], weighting="chi2")
    with pytest.raises(AnalysisError, match="no fixed-h runs"):
        fits.fit_groups([])
    with pytest.raises(AnalysisError, match="censored"):
        fits.fit_groups([FixedRun("c", 1.0, 2.0, censored=True, X_c_min_cm=5.0)])


# --------------------------------------------------------------------------- grouping


def test_grouping_chains_to_first_member():
    F = [1.2, 1.0, 1.16, 1.1, 3.0, 3.3, 3.46]
    groups = fits.group_by_flux(F, 0.15)
    vals = [sorted(F[i] for i in g) for g in groups]
    assert vals == [[1.0, 1.1], [1.16, 1.2], [3.0, 3.3], [3.46]]
    for v in vals:
        assert max(v) / min(v) <= 1.15


def test_grouping_independent_of_order_and_units():
    rng = np.random.default_rng(3)
    F = rng.uniform(0.3, 3.0, 40)
    ref = [sorted(F[i] for i in g) for g in fits.group_by_flux(F, 0.15)]
    for _ in range(5):
        p = rng.permutation(F)
        assert [sorted(p[i] for i in g) for g in fits.group_by_flux(p, 0.15)] == ref
    # mm^2/s instead of cm^2/s: the same partition of the runs
    idx = [sorted(g.tolist()) for g in fits.group_by_flux(F, 0.15)]
    idx_mm = [sorted(g.tolist()) for g in fits.group_by_flux(100 * F, 0.15)]
    assert idx_mm == idx


def test_grouping_tolerance_argument():
    with pytest.raises(InputError):
        fits.group_by_flux([1.0], -0.1)
    with pytest.raises(InputError):
        fits.group_by_flux([1.0], float("nan"))
    assert len(fits.group_by_flux([1.0, 1.0, 1.0 + 1e-9], 0.0)) == 2


def test_match_group():
    assert fits.match_group(1.05, [1.0, 2.0], 0.15) == 0
    assert fits.match_group(1.8, [1.0, 2.0], 0.15) == 1
    assert fits.match_group(1.5, [1.0, 2.0], 0.15) is None
    assert fits.match_group(1.0, [], 0.15) is None


# --------------------------------------------------------------------------- groups, censoring


def test_fit_groups_and_tc_consistency():
    rs = runs_for(3.3, 0.75, [1.5, 3, 6, 10], noise=0.02) + runs_for(3.3, 2.43, [1.5, 3, 6, 10], noise=0.02)
    res = fits.fit_groups(rs)
    assert len(res.groups) == 2
    for g in res.groups:
        assert g.P.P_s_cm1_5 == pytest.approx(3.3, rel=0.05)
        assert g.tc_line is not None and g.tc_line.cov is not None
        # t_c made by the triangular relation: every ratio is 1
        assert all(r == pytest.approx(1.0, rel=1e-12) for r in g.tc_ratio)
        assert g.quad.a_cm_1 == pytest.approx(1 / (3.3 * g.group.F_in_cm2_s) ** 2, rel=0.1)
    assert res.overall.n == 8


def test_censored_runs_do_not_change_estimates_and_are_checked():
    rs = runs_for(3.3, 1.0, [2, 4, 8], noise=0.03)
    base = fits.fit_groups(rs)
    cens = [FixedRun("c-ok", 1.05, 12.0, censored=True, X_c_min_cm=5.0),    # pred ~ 12 > 5
            FixedRun("c-bad", 0.98, 12.0, censored=True, X_c_min_cm=28.0),  # pred ~ 11 < 28
            FixedRun("c-far", 0.2, 5.0, censored=True, X_c_min_cm=1.0),     # no group
            FixedRun("c-low", 0.9, 3.0, censored=True, X_c_min_cm=2.0)]     # F below the group's first
    res = fits.fit_groups(rs + cens)
    g0, g1 = base.groups[0], res.groups[0]
    assert len(res.groups) == 1
    assert g1.P == g0.P and g1.quad == g0.quad and g1.tc_line == g0.tc_line
    assert res.overall == base.overall
    checks = {c.run_id: c for c in g1.censored_checks}
    assert set(checks) == {"c-ok", "c-bad", "c-low"}
    assert checks["c-ok"].consistent is True
    assert checks["c-bad"].consistent is False
    assert checks["c-ok"].X_c_pred_cm == pytest.approx(g1.P.P_s_cm1_5 * 1.05 * math.sqrt(12))
    assert [c.run_id for c in res.unassigned_censored] == ["c-far"]
    assert res.unassigned_censored[0].P_source == "overall"
    assert res.n_censored == 4 and res.n_censored_consistent == 3


def test_group_with_one_run_has_notes_not_nan():
    res = fits.fit_groups(runs_for(3.3, 1.0, [4.0]))
    g = res.groups[0]
    assert g.P.P_stderr is None and g.tc_line is None
    assert any("no t_c(h) line" in n for n in g.notes)


def test_duplicate_run_ids_refused():
    r = runs_for(3.3, 1.0, [2.0])[0]
    with pytest.raises(InputError, match="duplicate"):
        fits.fit_groups([r, r])


# --------------------------------------------------------------------------- spread, stderr, censoring


def test_t_quantile_against_scipy():
    from heaparchive.analysis.fits.stats import t_quantile

    for dof in (1, 2, 3, 4, 6, 10, 40):
        tol = 4e-3 if dof == 3 else 1e-3
        assert t_quantile(0.975, dof) == pytest.approx(stats.t.ppf(0.975, dof), abs=tol)
        assert t_quantile(0.025, dof) == pytest.approx(stats.t.ppf(0.025, dof), abs=tol)


def test_P_spread_is_not_the_stderr():
    # 20 % run-to-run scatter (the paper's +-0.65 on 3.27): sd ~ 0.2 P, sem ~ sd / sqrt(n)
    runs = runs_for(3.27, 1.0, np.linspace(1.0, 15.0, 200), noise=0.2, seed=4)
    f = fits.fit_P_runs(runs)
    assert f.P_sd == pytest.approx(0.2 * 3.27, rel=0.12)
    assert f.P_sem == f.P_stderr == pytest.approx(f.P_sd / math.sqrt(200), rel=1e-12)


def test_stderr_weighting_discounts_a_poorly_measured_run():
    base = runs_for(3.0, 1.0, [1.0, 2.0, 4.0, 8.0, 12.0], noise=0.05, seed=1)
    good = [FixedRun(r.run_id, r.F_in_cm2_s, r.h_cm, r.X_c_cm, r.t_c_s, r.theta_s_deg,
                     stderr=fits.RunStderrs(X_c_cm=0.01 * r.X_c_cm)) for r in base]
    bad_X = 3.0 * 1.0 * math.sqrt(6.0) * 1.6  # 60 % off, with a stderr that says so
    bad = FixedRun("bad", 1.0, 6.0, bad_X, None, 33.5, stderr=fits.RunStderrs(X_c_cm=0.6 * bad_X))
    plain = fits.fit_P_runs(base + [FixedRun("bad", 1.0, 6.0, bad_X, None, 33.5)])
    weighted = fits.fit_P_runs(good + [bad])
    assert weighted.stderr_weighted and not plain.stderr_weighted
    assert abs(weighted.P_s_cm1_5 - 3.0) < 0.5 * abs(plain.P_s_cm1_5 - 3.0)
    # small stderrs beside the scatter: (almost) the plain mean again
    same = fits.fit_P_runs(good)
    assert same.P_s_cm1_5 == pytest.approx(fits.fit_P_runs(base).P_s_cm1_5, rel=1e-3)


def test_censored_likelihood_matches_scipy_and_recovers_the_truth():
    from scipy import optimize

    rng = np.random.default_rng(5)
    P = 3.27 * (1 + 0.2 * rng.standard_normal(300))
    cut = 3.5  # runs whose X_c lies beyond the open end: only a bound
    obs, bounds = P[P < cut], np.full(int(np.sum(P >= cut)), cut)
    f = fits.fit_P_censored(obs, bounds)

    def nll(x):
        s = math.exp(x[1])
        return -(stats.norm.logpdf(obs, x[0], s).sum() + stats.norm.logsf(bounds, x[0], s).sum())

    ref = optimize.minimize(nll, [3.0, math.log(0.5)], method="Nelder-Mead",
                            options={"xatol": 1e-9, "fatol": 1e-12, "maxiter": 4000})
    assert f.P_s_cm1_5 == pytest.approx(ref.x[0], abs=1e-5)
    assert f.P_sd_ml == pytest.approx(math.exp(ref.x[1]), abs=1e-5)
    assert f.P_sd == pytest.approx(f.P_sd_ml * math.sqrt(300 / 299), rel=1e-12)  # small-sample corrected
    assert abs(f.P_s_cm1_5 - 3.27) < 2.5 * f.P_sem  # truth recovered
    assert np.mean(obs) < 3.27 - 5 * f.P_sem  # dropping the bounds biases P low
    assert f.n_censored == bounds.size and f.n_runs == obs.size


def test_free_exponents_and_trends():
    hs = [1.5, 3.0, 6.0, 10.0, 15.0]
    law = [FixedRun(f"r{F}-{h}", F, h, 3.27 * F * math.sqrt(h) * (1 + 0.05 * e), None, 33.5)
           for F, e0 in ((0.75, 0), (1.7, 1), (2.43, 2)) for h, e in zip(hs, np.random.default_rng(e0).standard_normal(5))]
    e = fits.fit_exponents(law)
    assert e.a_is_1 and e.b_is_half and e.a_lo < e.a < e.a_hi
    assert fits.fit_P_trend(law, "F_in_cm2_s").significant is False
    steep = [FixedRun(r.run_id, r.F_in_cm2_s, r.h_cm, r.X_c_cm * r.h_cm ** 0.3, None, 33.5) for r in law]
    e2 = fits.fit_exponents(steep)
    assert e2.b == pytest.approx(0.8, abs=0.05) and e2.b_is_half is False
    t = fits.fit_P_trend(steep, "h_cm")
    assert t.significant and t.slope > 0
    few = fits.fit_exponents(law[:3])
    assert few.a is None and "needs" in few.reason


def test_chi_square_quantiles_c4_and_the_sd_interval_match_scipy():
    from heaparchive.analysis.fits.stats import c4, chi2_quantile, sd_interval

    for k in (1, 2, 3, 7, 40):
        for p in (0.025, 0.5, 0.975):
            assert chi2_quantile(p, k) == pytest.approx(stats.chi2.ppf(p, k), rel=1e-8)
    for n in (2, 3, 8):
        ref = math.sqrt(2 / (n - 1)) * math.gamma(n / 2) / math.gamma((n - 1) / 2)
        assert c4(n) == pytest.approx(ref, rel=1e-12)
    lo, hi = sd_interval(0.62, 8)
    assert lo == pytest.approx(0.62 * math.sqrt(7 / stats.chi2.ppf(0.975, 7)), rel=1e-8)
    assert hi == pytest.approx(0.62 * math.sqrt(7 / stats.chi2.ppf(0.025, 7)), rel=1e-8)
    assert lo < 0.65 < hi  # one series of 8 runs cannot tell 0.62 from the paper's 0.65


def test_censored_P_small_sample_spread_and_t_interval():
    f = fits.fit_P_censored([3.0, 3.5, 2.8], [3.6])
    assert f.P_sd == pytest.approx(f.P_sd_ml * math.sqrt(4 / 3), rel=1e-12)
    lo, hi = f.interval
    q = stats.t.ppf(0.975, 2)  # k = 3 runs with a transition, less one
    assert (hi - lo) / 2 == pytest.approx(q * f.P_sem, rel=5e-3)
    plain = fits.fit_P_censored([3.0, 3.5, 2.8, 3.3], [])
    assert plain.P_sd == pytest.approx(np.std([3.0, 3.5, 2.8, 3.3], ddof=1), rel=1e-6)  # ddof 1 when nothing is censored
