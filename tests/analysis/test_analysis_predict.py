"""Variable-h predictions: closed forms, robustness, uncertainties."""

import math
from decimal import Decimal, getcontext

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from heaparchive.analysis import fits, predict
from heaparchive.analysis.fits import FixedRun
from heaparchive.analysis.predict import VariableRun
from heaparchive.errors import AnalysisError, InputError

TH = 33.5
TAN = math.tan(math.radians(TH))

getcontext().prec = 60


def ref_root(a: float, h0: float, theta: float) -> Decimal:
    """Positive root of a X^2 + T X - h0 in 60-digit decimal arithmetic."""
    T = Decimal(math.tan(math.radians(theta)))  # same double T as the code
    a, h0 = Decimal(a), Decimal(h0)
    if a == 0:
        return h0 / T
    return (-T + (T * T + 4 * a * h0).sqrt()) / (2 * a)


@settings(max_examples=80, deadline=None)
@given(a=st.floats(1e-12, 1e6), h0=st.floats(1e-6, 1e3), th=st.floats(5.0, 60.0))
def test_crossing_x_matches_quadratic_root_to_1e9(a, h0, th):
    X = predict.crossing_x_cm(a, h0, th)
    ref = ref_root(a, h0, th)
    assert abs(Decimal(X) - ref) <= Decimal("1e-9") * ref
    # substituting back: a X^2 + T X = h0
    T = math.tan(math.radians(th))
    assert a * X * X + T * X == pytest.approx(h0, rel=1e-9)


def test_crossing_x_limits_and_vectorised():
    assert predict.crossing_x_cm(0.0, 10.0, TH) == pytest.approx(10.0 / TAN, rel=1e-15)
    assert predict.crossing_x_cm(0.5, 0.0, TH) == 0.0
    X = predict.crossing_x_cm(np.array([0.01, 0.1, 1.0]), np.array([[5.0], [20.0]]), TH)
    assert X.shape == (2, 3)
    # the naive root formula loses digits for tiny a h0; ours does not
    a, h0 = 1e-14, 1.0
    naive = (-TAN + math.sqrt(TAN ** 2 + 4 * a * h0)) / (2 * a)
    good = predict.crossing_x_cm(a, h0, TH)
    assert abs(good - float(ref_root(a, h0, TH))) < 1e-12 * good
    assert abs(naive - good) > 1e-6 * good  # cancellation shows in the naive form
    with pytest.raises(InputError):
        predict.crossing_x_cm(-1.0, 1.0, TH)


@settings(max_examples=60, deadline=None)
@given(P=st.floats(0.1, 20.0), F=st.floats(1e-4, 1e3), h0=st.floats(1e-3, 200.0))
def test_crossing_x_P_is_the_quadratic_with_a_1_over_PF2(P, F, h0):
    X = predict.crossing_x_P_cm(P, F, h0, TH)
    assert X == pytest.approx(predict.crossing_x_cm(1 / (P * F) ** 2, h0, TH), rel=1e-9)
    # X = P F sqrt(h0 - X tan), substituted in the well-conditioned form X^2/(PF)^2 + X tan = h0
    assert X * X / (P * F) ** 2 + X * TAN == pytest.approx(h0, rel=1e-9)


@settings(max_examples=80, deadline=None)
@given(b0=st.floats(-50.0, 50.0), b1=st.floats(-5.0, 50.0), h0=st.floats(0.5, 100.0),
       F=st.floats(1e-3, 1e2))
def test_crossing_t_substitutes_back(b0, b1, h0, F):
    t, h_c, why = predict.crossing_t_s((b0, b1), h0, F, TH)
    C = b0 + b1 * h0
    if t is None:
        assert isinstance(why, str) and why
        assert C <= 0 or h_c is None
        return
    assert why is None and t > 0
    h_t = h0 - math.sqrt(2 * F * t * TAN)
    assert h_t == pytest.approx(h_c, rel=1e-9, abs=1e-12 * h0)
    # on the line: t = b0 + b1 h(t)
    assert t == pytest.approx(b0 + b1 * h_t, rel=1e-9, abs=1e-9 * (abs(b0) + abs(b1) * h0))
    # it is the first crossing: just before it the run is still below the fixed-h line
    t_before = 0.999 * t
    assert t_before < b0 + b1 * (h0 - math.sqrt(2 * F * t_before * TAN)) + 1e-9 * (abs(b0) + abs(b1) * h0)


def test_crossing_t_special_cases():
    # b1 = 0: t = b0
    t, h_c, why = predict.crossing_t_s((12.0, 0.0), 20.0, 1.0, TH)
    assert t == pytest.approx(12.0, rel=1e-14)
    assert h_c == pytest.approx(20.0 - math.sqrt(2 * 12.0 * TAN), rel=1e-12)
    # the line gives t_c <= 0 at h0: no crossing, with a reason
    t, h_c, why = predict.crossing_t_s((-10.0, 0.1), 20.0, 1.0, TH)
    assert t is None and "no crossing" in why
    # crossing below h = 0: reported
    t, h_c, why = predict.crossing_t_s((1000.0, -1.0), 5.0, 1.0, TH)
    assert t is None and "h =" in why


def _group(P=3.3, F=1.0, hs=(1.5, 3.0, 6.0, 10.0), noise=0.02, seed=1):
    rng = np.random.default_rng(seed)
    rs = []
    for j, h in enumerate(hs):
        X = P * F * math.sqrt(h) * (1 + noise * rng.standard_normal())
        rs.append(FixedRun(f"g{j}", F, h, X, X * X * TAN / (2 * F), TH))
    return fits.fit_groups(rs).groups[0]


def test_predict_run_against_truth():
    g = _group()
    X_true = predict.crossing_x_P_cm(3.3, 1.0, 15.0, TH)
    run = VariableRun("v", 1.0, 15.0, TH, X_true, X_true ** 2 * TAN / 2)
    p = predict.predict_run(run, g)
    assert p.X_c.value == pytest.approx(X_true, rel=0.05)
    assert p.X_c_from_P.value == pytest.approx(X_true, rel=0.05)
    assert p.t_c.value == pytest.approx(run.t_c_s, rel=0.10)
    assert p.t_c_triangular.value == pytest.approx(run.t_c_s, rel=0.10)
    for e in (p.X_c, p.X_c_from_P, p.t_c, p.t_c_triangular):
        assert e.stderr is not None and 0 < e.stderr < 0.2 * e.value
    assert p.theta_s_source == "run"


def test_delta_method_matches_finite_differences_and_bootstrap():
    g = _group(noise=0.05)
    q, line = g.quad, g.tc_line
    X = predict.predict_x_c(q, 15.0, TH, length_cm=None)
    eps = 1e-6 * q.a_cm_1
    dXda = (predict.crossing_x_cm(q.a_cm_1 + eps, 15.0, TH) - predict.crossing_x_cm(q.a_cm_1 - eps, 15.0, TH)) / (2 * eps)
    assert X.stderr == pytest.approx(abs(dXda) * q.a_stderr, rel=1e-5)
    Xb = predict.predict_x_c(q, 15.0, TH, length_cm=None, uncertainty="bootstrap", n_boot=4000,
                             rng=np.random.default_rng(5))
    assert Xb.value == X.value
    assert Xb.stderr == pytest.approx(X.stderr, rel=0.15)
    # t: delta against finite differences in (t_mean, b1), which are uncorrelated
    t = predict.predict_t_c(line, 15.0, 1.0, TH, length_cm=None)

    def t_of(tm, b1):
        b0 = tm - b1 * line.h_mean_cm
        return predict.crossing_t_s((b0, b1), 15.0, 1.0, TH)[0]

    e1, e2 = 1e-6 * abs(line.t_mean_s), 1e-6 * abs(line.slope_s_cm)
    d_tm = (t_of(line.t_mean_s + e1, line.slope_s_cm) - t_of(line.t_mean_s - e1, line.slope_s_cm)) / (2 * e1)
    d_b1 = (t_of(line.t_mean_s, line.slope_s_cm + e2) - t_of(line.t_mean_s, line.slope_s_cm - e2)) / (2 * e2)
    var = d_tm ** 2 * line.resid_var_s2 / line.sum_w + d_b1 ** 2 * line.resid_var_s2 / line.sxx_cm2
    assert t.stderr == pytest.approx(math.sqrt(var), rel=1e-4)
    tb = predict.predict_t_c(line, 15.0, 1.0, TH, length_cm=None, uncertainty="bootstrap",
                             n_boot=4000, rng=np.random.default_rng(5))
    assert tb.stderr == pytest.approx(t.stderr, rel=0.15)


def test_bootstrap_is_seeded_and_uses_no_global_state():
    g = _group(noise=0.05)
    run = VariableRun("v", 1.0, 15.0, TH)
    a = predict.predict_run(run, g, uncertainty="bootstrap", n_boot=300, seed=7)
    np.random.seed(123)
    _ = np.random.random(10)
    b = predict.predict_run(run, g, uncertainty="bootstrap", n_boot=300, seed=7)
    c = predict.predict_run(run, g, uncertainty="bootstrap", n_boot=300, seed=8)
    assert a.X_c.stderr == b.X_c.stderr and a.t_c.stderr == b.t_c.stderr
    assert a.X_c.stderr != c.X_c.stderr


def test_no_crossing_before_open_end_and_no_group():
    g = _group(F=3.0)
    run = VariableRun("v", 3.0, 40.0, TH)  # X_true ~ 32 cm > 28 cm
    p = predict.predict_run(run, g, length_cm=28.0)
    assert p.X_c.value is None and "open end" in p.X_c.reason
    assert p.t_c.value is None and "open end" in p.t_c.reason
    p = predict.predict_run(run, g, length_cm=None)
    assert p.X_c.value == pytest.approx(predict.crossing_x_P_cm(3.3, 3.0, 40.0, TH), rel=0.05)
    p = predict.predict_run(run, None)
    assert p.X_c.value is None and "no fixed-h group" in p.X_c.reason
    assert p.t_c.value is None and p.X_c_from_P.value is None


def test_theta_fallback_to_group_and_missing_theta():
    g = _group()
    p = predict.predict_run(VariableRun("v", 1.0, 15.0, None), g)
    assert p.theta_s_source == "group" and p.theta_s_deg == pytest.approx(TH)
    rs = [FixedRun(f"n{j}", 1.0, h, 3.3 * math.sqrt(h), None, None) for j, h in enumerate((2.0, 5.0))]
    g2 = fits.fit_groups(rs).groups[0]
    p = predict.predict_run(VariableRun("v", 1.0, 15.0, None), g2)
    assert p.X_c.value is None and "theta_s" in p.X_c.reason


def test_t_c_needs_two_runs_with_t_c_but_not_two_heights():
    """The t_c(h) line goes through the origin (the model): runs at one h give it; one run with t_c does not."""
    rs = [FixedRun(f"n{j}", 1.0, 4.0, 3.3 * 2.0 * (1 + 0.01 * j), 10.0 + j, TH) for j in range(3)]
    g = fits.fit_groups(rs).groups[0]
    assert g.tc_line is None  # the free line of Fig. 5b needs two heights
    p = predict.predict_run(VariableRun("v", 1.0, 15.0, TH), g)
    assert p.X_c.value is not None and p.t_c.value is not None
    one_t = [FixedRun("a", 1.0, 4.0, 6.6, 10.0, TH), FixedRun("b", 1.0, 6.0, 8.0, None, TH)]
    p = predict.predict_run(VariableRun("v", 1.0, 15.0, TH), fits.fit_groups(one_t).groups[0])
    assert p.t_c.value is None and "2 needed" in p.t_c.reason


def test_bad_arguments():
    g = _group()
    run = VariableRun("v", 1.0, 15.0, TH)
    with pytest.raises(InputError):
        predict.predict_run(run, g, uncertainty="jackknife")
    with pytest.raises(InputError):
        predict.predict_run(run, g, uncertainty="bootstrap", n_boot=1)
    with pytest.raises(InputError):
        predict.predict_run(run, g, length_cm=-1.0)
    for kw in (dict(F_in_cm2_s=0.0), dict(h0_cm=float("nan")), dict(F_in_cm2_s=-2.0)):
        with pytest.raises(AnalysisError):
            VariableRun(**{**dict(run_id="v", F_in_cm2_s=1.0, h0_cm=15.0), **kw})


# --------------------------------------------------------------------------- prediction intervals, flux scaling


def _scatter_trial(rng, F=0.75, h0=23.5, sd=0.2, P=3.27, hs=(1.5, 3.0, 5.0, 8.0, 12.0, 15.0, 20.0, 25.0)):
    """Fixed-h runs X_c = P F sqrt(h) (1 + eps), eps ~ N(0, sd), t_c from mass conservation,
    and a new variable-h run drawn from the same law: (group fit, run, X_true, t_true)."""
    runs = []
    for j, h in enumerate(hs):
        X = P * F * math.sqrt(h) * (1 + sd * rng.standard_normal())
        runs.append(FixedRun(f"f{j}", F, h, X, X * X * TAN / (2 * F), TH))
    gf = fits.fit_groups(runs).groups[0]
    P_new = P * (1 + sd * rng.standard_normal())
    X_true = predict.crossing_x_P_cm(P_new, F, h0, TH)
    return gf, VariableRun("v", F, h0, TH), X_true, X_true ** 2 * TAN / (2 * F)


def test_prediction_intervals_cover_a_new_run():
    """With a known 20 % scatter the 95 % interval for a new run covers ~95 % of new runs;
    the fitted curve's confidence band alone (value +- 1.96 stderr) covers far fewer."""
    rng = np.random.default_rng(12)
    n, inx, int_, band = 300, 0, 0, 0
    for _ in range(n):
        gf, v, Xt, tt = _scatter_trial(rng)
        p = predict.predict_run(v, gf, length_cm=None)
        inx += p.X_c_interval.lo <= Xt <= p.X_c_interval.hi
        int_ += p.t_c_interval.lo <= tt <= p.t_c_interval.hi
        band += abs(p.X_c.value - Xt) <= 1.96 * p.X_c.stderr
    assert 0.91 <= inx / n <= 0.99
    assert 0.88 <= int_ / n <= 0.995
    assert band / n < 0.75


def test_per_flux_scaling_removes_the_flux_mismatch_bias():
    """A variable-h run at 1.14 x the group's flux (inside flux_tol 0.15): the group's curve
    as fitted puts its mean flux in place of the run's and predicts X_c 6-10 % short;
    per-flux scaling predicts the truth."""
    F, P, h0 = 2.43, 3.27, 23.5
    runs = [FixedRun(f"f{j}", F, h, P * F * math.sqrt(h), (P * F) ** 2 * h * TAN / (2 * F), TH)
            for j, h in enumerate((1.5, 3.0, 6.0, 10.0, 15.0))]
    gf = fits.fit_groups(runs).groups[0]
    Fv = 1.14 * F
    X_true = predict.crossing_x_P_cm(P, Fv, h0, TH)
    t_true = X_true ** 2 * TAN / (2 * Fv)
    v = VariableRun("v", Fv, h0, TH)
    grp = predict.predict_run(v, gf, length_cm=None, flux_scaling="group")
    per = predict.predict_run(v, gf, length_cm=None)
    assert per.flux_scaling == "per-flux" and grp.flux_scaling == "group"
    bias = grp.X_c.value / X_true - 1
    assert -0.10 <= bias <= -0.06
    assert per.X_c.value == pytest.approx(X_true, rel=1e-9)
    assert per.t_c.value == pytest.approx(t_true, rel=1e-6)
    assert grp.t_c.value / t_true - 1 < -0.05
    with pytest.raises(InputError):
        predict.predict_run(v, gf, flux_scaling="magic")
