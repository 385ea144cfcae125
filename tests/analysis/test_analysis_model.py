"""The paper's equations against the paper's numbers (Table 1, Fig. 2, Fig. 4, Fig. 5)."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from heaparchive.analysis import model as m
from heaparchive.errors import InputError

K = m.PAPER.model_kwargs()


def test_paper_constants_are_table_1():
    c = m.PaperConstants()
    assert (c.w_cm, c.theta_s_deg, c.mu_w, c.delta_stop_cm, c.alpha) == (1.2, 33.5, 0.18, 0.15, 0.30)
    with pytest.raises(Exception):
        c.alpha = 0.5  # frozen


def test_prefactor_from_table_1_matches_paper():
    # P = 3 * 0.30 * 1.2 * sin(33.5) / (sqrt(2*981) * 0.18 * 0.15^2) = 3.3228 s/cm^1.5;
    # the paper quotes 3.27 +- 0.65 (its alpha = 0.30 is rounded): within 2 %, far inside 1 stderr.
    P = m.prefactor_P(**K)
    expected = 3 * 0.30 * 1.2 * math.sin(math.radians(33.5)) / (math.sqrt(2 * 981) * 0.18 * 0.15 ** 2)
    assert P == pytest.approx(expected, rel=1e-12)
    assert P == pytest.approx(3.3228, abs=5e-4)
    assert abs(P - m.P_PAPER_S_CM1_5) < 0.02 * m.P_PAPER_S_CM1_5
    assert abs(P - m.P_PAPER_S_CM1_5) < m.P_PAPER_STDERR_S_CM1_5
    assert m.PAPER.P_s_cm1_5 == P


def test_alpha_round_trip_and_paper_alpha():
    P = m.prefactor_P(**K)
    assert m.alpha_from_P(P, **m.PAPER.geometry_kwargs()) == pytest.approx(0.30, rel=1e-12)
    # the paper's P = 3.27 gives alpha = 0.295, which the paper rounds to 0.30
    assert m.alpha_from_P(3.27, **m.PAPER.geometry_kwargs()) == pytest.approx(0.30, abs=0.006)


def test_x_c_fig2_example():
    # F = 2.68 cm^2/s, h = 1.5 cm: model 10.91 cm against the measured 10.3 cm (Fig. 2):
    # 5.9 % high, inside the paper's stated 18 % agreement band; we assert 10 %.
    X = m.x_c_cm(2.68, 1.5, **K)
    assert X == pytest.approx(m.prefactor_P(**K) * 2.68 * math.sqrt(1.5), rel=1e-12)
    assert X == pytest.approx(10.3, rel=0.10)
    assert X == pytest.approx(10.907, abs=2e-3)


def test_t_c_equation_equals_triangular_heap_of_x_c():
    # Eq. (transition2) is Eq. (transition) substituted into F t_c = X_c^2 tan / 2
    F = np.array([0.42, 0.75, 1.7, 2.68])[:, None]
    h = np.array([1.0, 1.5, 5.0, 15.0])[None, :]
    t1 = m.t_c_s(F, h, **K)
    t2 = m.t_c_triangular_s(m.x_c_cm(F, h, **K), 33.5, F)
    t3 = m.t_c_from_P_s(m.prefactor_P(**K), F, h, 33.5)
    assert t1.shape == (4, 4)
    np.testing.assert_allclose(t1, t2, rtol=1e-12)
    np.testing.assert_allclose(t1, t3, rtol=1e-12)
    # Fig. 2 example: 14.7 s from the model (the paper reads ~20 s off its Fig. 2; the
    # triangular relation with the measured X_c = 10.3 cm gives 13.1 s)
    assert m.t_c_s(2.68, 1.5, **K) == pytest.approx(14.69, abs=0.01)
    assert m.t_c_triangular_s(10.3, 33.5, 2.68) == pytest.approx(13.1, abs=0.05)


def test_fig5_grey_lines():
    tan = math.tan(math.radians(33.5))
    assert tan == pytest.approx(0.662, abs=5e-4)
    assert tan == pytest.approx(0.67, abs=0.01)  # the paper's rounded "0.67 x"
    x = np.linspace(0, 28, 15)
    np.testing.assert_allclose(m.variable_h_of_x(23.5, x, 33.5), 23.5 - tan * x, rtol=1e-14)
    k = math.sqrt(2 * 0.75 * tan)
    assert k == pytest.approx(0.996, abs=5e-4)
    assert k == pytest.approx(0.99, abs=0.01)  # the paper's "0.99 cm s^-1/2 sqrt(t)"
    t = np.linspace(0, 200, 11)
    np.testing.assert_allclose(m.variable_h_of_t(23.5, t, 0.75, 33.5), 23.5 - k * np.sqrt(t),
                               rtol=1e-14)
    # the two descriptions agree on a triangular heap: h(t) = h(X(t))
    X = m.x_triangular_cm(t, 0.75, 33.5)
    np.testing.assert_allclose(m.variable_h_of_x(23.5, X, 33.5),
                               m.variable_h_of_t(23.5, t, 0.75, 33.5), rtol=1e-12, atol=1e-12)


def test_scalar_in_float_out_array_in_array_out():
    assert isinstance(m.x_c_cm(1.0, 2.0, **K), float)
    out = m.x_c_cm(np.array([1.0, 2.0]), 2.0, **K)
    assert isinstance(out, np.ndarray) and out.shape == (2,)
    assert out[1] == pytest.approx(2 * out[0])


@pytest.mark.parametrize("call", [
    lambda: m.x_c_cm(1.0, -1.0, **K),
    lambda: m.x_c_cm(-1.0, 1.0, **K),
    lambda: m.t_c_triangular_s(5.0, 33.5, 0.0),
    lambda: m.variable_h_of_t(20.0, -1.0, 1.0, 33.5),
    lambda: m.prefactor_P(**{**K, "theta_s_deg": 95.0}),
    lambda: m.prefactor_P(**{**K, "delta_stop_cm": 0.0}),
    lambda: m.x_c_cm("abc", 1.0, **K),
])
def test_domain_errors(call):
    with pytest.raises(InputError):
        call()


@settings(max_examples=40, deadline=None)
@given(F=st.floats(1e-4, 1e3), h=st.floats(1e-6, 100.0), alpha=st.floats(0.01, 1.0),
       th=st.floats(5.0, 60.0))
def test_scalings(F, h, alpha, th):
    kw = {**K, "alpha": alpha, "theta_s_deg": th}
    X = m.x_c_cm(F, h, **kw)
    assert math.isfinite(X) and X > 0
    assert m.x_c_cm(2 * F, h, **kw) == pytest.approx(2 * X, rel=1e-12)
    assert m.x_c_cm(F, 4 * h, **kw) == pytest.approx(2 * X, rel=1e-12)
    assert m.t_c_s(F, h, **kw) == pytest.approx(m.t_c_triangular_s(X, th, F), rel=1e-10)


def test_identifiable_group_and_delta_stop_from_grain():
    # alpha / (mu_w delta_stop^2) of Table 1: 0.30 / (0.18 * 0.15^2) = 74.07 cm^-2, and P with it
    G = m.identifiable_group_cm_2(m.PAPER.P_s_cm1_5, w_cm=1.2, theta_s_deg=33.5)
    assert G == pytest.approx(0.30 / (0.18 * 0.15 ** 2), rel=1e-12)
    assert m.delta_stop_from_grain_cm(0.01) == pytest.approx(0.15)
    # only the group is identifiable: alpha and mu_w delta_stop^2 scaled together give the same P
    P1 = m.prefactor_P(alpha=0.3, w_cm=1.2, theta_s_deg=33.5, mu_w=0.18, delta_stop_cm=0.15)
    P2 = m.prefactor_P(alpha=0.6, w_cm=1.2, theta_s_deg=33.5, mu_w=0.36, delta_stop_cm=0.15)
    assert P1 == pytest.approx(P2, rel=1e-12)
    assert m.alpha_from_P(3.27, **m.PAPER.geometry_kwargs()) == pytest.approx(
        m.identifiable_group_cm_2(3.27, w_cm=1.2, theta_s_deg=33.5) * 0.18 * 0.15 ** 2, rel=1e-12)
    with pytest.raises(InputError):
        m.delta_stop_from_grain_cm(-0.01)
    assert m.P_PAPER_SD_S_CM1_5 == 0.65
