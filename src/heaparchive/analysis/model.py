"""The paper's model equations: pure, vectorised (numpy broadcasting), units in names.

Source: Alonso-Llanes et al., "Continuous to intermittent flows in growing
granular heaps" (``/work/shared/reference/growing-heaps.tex``):

* transition length (Eq. ``transition``)::

      X_c = 3 alpha w sin(theta_s) / (sqrt(2 g) mu_w delta_stop^2) * F_in * h^(1/2)
          = P * F_in * sqrt(h)

* transition time (Eq. ``transition2``)::

      t_c = 9 alpha^2 w^2 sin^2(theta_s) tan(theta_s) / (4 g mu_w^2 delta_stop^4) * F_in * h
          = P^2 tan(theta_s) / 2 * F_in * h

* triangular heap, mass conservation (Eq. B1): ``F_in t_c = X_c^2 tan(theta_s) / 2``
* variable-h runs (Section "Predicting the transition"):
  ``h(X) = h0 - X tan(theta_s)`` and ``h(t) = h0 - sqrt(2 F t tan(theta_s))``.

Units: lengths in cm, times in s, fluxes in cm^2/s (F_in = Q_in / w), angles in
degrees, g = 981 cm/s^2, P in s/cm^1.5.

Every function accepts scalars or arrays and broadcasts; a 0-d result is
returned as a Python ``float``, otherwise an ``numpy.ndarray``.  Arguments
outside the physical domain (negative heights or times, non-positive widths,
friction or delta_stop, angles outside (0, 90) deg) raise
:class:`heaparchive.errors.InputError`; NaN inputs propagate as NaN (these are
pure formulas: the fitting layer is the one that refuses NaN data).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from heaparchive.errors import InputError

__all__ = [
    "G_CM_S2",
    "PaperConstants",
    "PAPER",
    "P_PAPER_S_CM1_5",
    "P_PAPER_SD_S_CM1_5",
    "P_PAPER_STDERR_S_CM1_5",
    "prefactor_P",
    "alpha_from_P",
    "identifiable_group_cm_2",
    "delta_stop_from_grain_cm",
    "DELTA_STOP_PER_GRAIN",
    "x_c_cm",
    "x_c_from_P_cm",
    "t_c_s",
    "t_c_from_P_s",
    "t_c_triangular_s",
    "x_triangular_cm",
    "variable_h_of_x",
    "variable_h_of_t",
]

#: Gravitational acceleration used by the paper, cm/s^2.
G_CM_S2 = 981.0

#: delta_stop in grain diameters (Table 1: 15 d = 0.15 cm for d = 100 um).
DELTA_STOP_PER_GRAIN = 15.0

#: The paper's fitted prefactor and its "+-" (Fig. 4 caption), s/cm^1.5.  The 0.65 is the
#: run-to-run spread of P (about 20 %, the paper's "within 18 %"), not a standard error of
#: the mean, though the caption calls it a standard error.
P_PAPER_S_CM1_5 = 3.27
P_PAPER_SD_S_CM1_5 = 0.65
P_PAPER_STDERR_S_CM1_5 = P_PAPER_SD_S_CM1_5  # the old, misleading name


@dataclass(frozen=True)
class PaperConstants:
    """Table 1 of the paper (plus the cell width of the Methods section).

    ``alpha`` is the paper's only free parameter (fitted); ``theta_s_deg`` is
    measured, ``mu_w`` and ``delta_stop_cm`` (= 15 d, d = 100 um) come from the
    literature.
    """

    alpha: float = 0.30
    w_cm: float = 1.2
    theta_s_deg: float = 33.5
    mu_w: float = 0.18
    delta_stop_cm: float = 0.15

    def model_kwargs(self) -> dict[str, float]:
        """Keyword arguments for :func:`x_c_cm`, :func:`t_c_s`, :func:`prefactor_P`."""
        return asdict(self)

    def geometry_kwargs(self) -> dict[str, float]:
        """Keyword arguments for :func:`alpha_from_P` (everything but alpha)."""
        d = asdict(self)
        d.pop("alpha")
        return d

    @property
    def P_s_cm1_5(self) -> float:
        """The prefactor these constants imply (about 3.32 s/cm^1.5)."""
        return prefactor_P(**self.model_kwargs())


#: The paper's values.
PAPER = PaperConstants()


# --------------------------------------------------------------------------- helpers


def _arr(x: Any, name: str) -> np.ndarray:
    try:
        a = np.asarray(x, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InputError(f"{name} must be a number or an array of numbers, got {x!r}") from exc
    return a


def _out(a: np.ndarray) -> float | np.ndarray:
    a = np.asarray(a)
    return float(a) if a.ndim == 0 else a


def _check(a: np.ndarray, name: str, *, lo: float | None = None, lo_open: bool = False,
           hi: float | None = None, hi_open: bool = False) -> None:
    """Raise InputError when a finite entry of ``a`` lies outside the domain."""
    fin = np.atleast_1d(a)
    fin = fin[np.isfinite(fin)]
    if fin.size == 0:
        return
    if lo is not None:
        bad = fin <= lo if lo_open else fin < lo
        if np.any(bad):
            rel = ">" if lo_open else ">="
            raise InputError(f"{name} must be {rel} {lo:g}, got {fin[bad][0]!r}")
    if hi is not None:
        bad = fin >= hi if hi_open else fin > hi
        if np.any(bad):
            rel = "<" if hi_open else "<="
            raise InputError(f"{name} must be {rel} {hi:g}, got {fin[bad][0]!r}")


def _nonneg(x: Any, name: str) -> np.ndarray:
    """``x`` as an array whose finite entries are >= 0 (InputError otherwise)."""
    a = _arr(x, name)
    _check(a, name, lo=0.0)
    return a


def _theta_rad(theta_s_deg: Any) -> np.ndarray:
    th = _arr(theta_s_deg, "theta_s_deg")
    _check(th, "theta_s_deg", lo=0.0, lo_open=True, hi=90.0, hi_open=True)
    return np.radians(th)


def _geometry(w_cm: Any, theta_s_deg: Any, mu_w: Any, delta_stop_cm: Any):
    w = _arr(w_cm, "w_cm")
    mu = _arr(mu_w, "mu_w")
    d = _arr(delta_stop_cm, "delta_stop_cm")
    _check(w, "w_cm", lo=0.0, lo_open=True)
    _check(mu, "mu_w", lo=0.0, lo_open=True)
    _check(d, "delta_stop_cm", lo=0.0, lo_open=True)
    return w, _theta_rad(theta_s_deg), mu, d


# --------------------------------------------------------------------------- model


def prefactor_P(*, alpha: Any, w_cm: Any, theta_s_deg: Any, mu_w: Any, delta_stop_cm: Any,
                g_cm_s2: float = G_CM_S2) -> float | np.ndarray:
    """P = 3 alpha w sin(theta_s) / (sqrt(2 g) mu_w delta_stop^2), in s/cm^1.5."""
    a = _nonneg(alpha, "alpha")
    w, th, mu, d = _geometry(w_cm, theta_s_deg, mu_w, delta_stop_cm)
    return _out(3.0 * a * w * np.sin(th) / (np.sqrt(2.0 * g_cm_s2) * mu * d * d))


def alpha_from_P(P_s_cm1_5: Any, *, w_cm: Any, theta_s_deg: Any, mu_w: Any,
                 delta_stop_cm: Any, g_cm_s2: float = G_CM_S2) -> float | np.ndarray:
    """Inverse of :func:`prefactor_P`: alpha = P sqrt(2 g) mu_w delta_stop^2 / (3 w sin theta_s)."""
    _, _, mu, d = _geometry(w_cm, theta_s_deg, mu_w, delta_stop_cm)
    G = identifiable_group_cm_2(P_s_cm1_5, w_cm=w_cm, theta_s_deg=theta_s_deg, g_cm_s2=g_cm_s2)
    return _out(G * mu * d * d)


def identifiable_group_cm_2(P_s_cm1_5: Any, *, w_cm: Any, theta_s_deg: Any,
                            g_cm_s2: float = G_CM_S2) -> float | np.ndarray:
    """alpha / (mu_w delta_stop^2) = P sqrt(2 g) / (3 w sin theta_s), cm^-2: all that X_c
    data determine of alpha, mu_w and delta_stop (they enter P only as this group)."""
    P = _nonneg(P_s_cm1_5, "P_s_cm1_5")
    w = _arr(w_cm, "w_cm")
    _check(w, "w_cm", lo=0.0, lo_open=True)
    th = _theta_rad(theta_s_deg)
    return _out(P * np.sqrt(2.0 * g_cm_s2) / (3.0 * w * np.sin(th)))


def delta_stop_from_grain_cm(grain_diameter_cm: Any) -> float | np.ndarray:
    """delta_stop = 15 d (Table 1, after Lemieux & Durian), cm."""
    d = _arr(grain_diameter_cm, "grain_diameter_cm")
    _check(d, "grain_diameter_cm", lo=0.0, lo_open=True)
    return _out(DELTA_STOP_PER_GRAIN * d)


def x_c_from_P_cm(P_s_cm1_5: Any, F_in_cm2_s: Any, h_cm: Any) -> float | np.ndarray:
    """X_c = P F_in sqrt(h), cm."""
    P = _nonneg(P_s_cm1_5, "P_s_cm1_5")
    F = _nonneg(F_in_cm2_s, "F_in_cm2_s")
    h = _nonneg(h_cm, "h_cm")
    return _out(P * F * np.sqrt(h))


def x_c_cm(F_in_cm2_s: Any, h_cm: Any, *, alpha: Any, w_cm: Any, theta_s_deg: Any,
           mu_w: Any, delta_stop_cm: Any, g_cm_s2: float = G_CM_S2) -> float | np.ndarray:
    """Transition length X_c (cm), the paper's Eq. (transition)."""
    P = prefactor_P(alpha=alpha, w_cm=w_cm, theta_s_deg=theta_s_deg, mu_w=mu_w,
                    delta_stop_cm=delta_stop_cm, g_cm_s2=g_cm_s2)
    return x_c_from_P_cm(P, F_in_cm2_s, h_cm)


def t_c_from_P_s(P_s_cm1_5: Any, F_in_cm2_s: Any, h_cm: Any, theta_s_deg: Any) -> float | np.ndarray:
    """t_c = P^2 tan(theta_s) F_in h / 2, s (Eq. transition2 written with P)."""
    P = _nonneg(P_s_cm1_5, "P_s_cm1_5")
    F = _nonneg(F_in_cm2_s, "F_in_cm2_s")
    h = _nonneg(h_cm, "h_cm")
    th = _theta_rad(theta_s_deg)
    return _out(0.5 * P * P * np.tan(th) * F * h)


def t_c_s(F_in_cm2_s: Any, h_cm: Any, *, alpha: Any, w_cm: Any, theta_s_deg: Any,
          mu_w: Any, delta_stop_cm: Any, g_cm_s2: float = G_CM_S2) -> float | np.ndarray:
    """Transition time t_c (s), the paper's Eq. (transition2):
    9 alpha^2 w^2 sin^2 tan / (4 g mu_w^2 delta_stop^4) F_in h."""
    a = _nonneg(alpha, "alpha")
    w, th, mu, d = _geometry(w_cm, theta_s_deg, mu_w, delta_stop_cm)
    F = _nonneg(F_in_cm2_s, "F_in_cm2_s")
    h = _nonneg(h_cm, "h_cm")
    s = np.sin(th)
    coef = 9.0 * a * a * w * w * s * s * np.tan(th) / (4.0 * g_cm_s2 * mu * mu * d ** 4)
    return _out(coef * F * h)


def t_c_triangular_s(X_c_cm: Any, theta_s_deg: Any, F_in_cm2_s: Any) -> float | np.ndarray:
    """t_c = X_c^2 tan(theta_s) / (2 F_in), s: a triangular heap of slope theta_s
    fed at F_in (mass conservation, Eq. B1).  F_in must be > 0."""
    X = _nonneg(X_c_cm, "X_c_cm")
    F = _arr(F_in_cm2_s, "F_in_cm2_s")
    _check(F, "F_in_cm2_s", lo=0.0, lo_open=True)
    th = _theta_rad(theta_s_deg)
    return _out(X * X * np.tan(th) / (2.0 * F))


def x_triangular_cm(t_s: Any, F_in_cm2_s: Any, theta_s_deg: Any) -> float | np.ndarray:
    """Base length of a triangular heap of slope theta_s after time t at flux F_in:
    X = sqrt(2 F t / tan(theta_s)), cm (the X ~ t^(1/2) law of Fig. 2)."""
    t = _nonneg(t_s, "t_s")
    F = _nonneg(F_in_cm2_s, "F_in_cm2_s")
    th = _theta_rad(theta_s_deg)
    return _out(np.sqrt(2.0 * F * t / np.tan(th)))


def variable_h_of_x(h0_cm: Any, x_cm: Any, theta_s_deg: Any) -> float | np.ndarray:
    """Deposition height of a variable-h run against base length: h = h0 - X tan(theta_s), cm.
    (Negative values mean the heap would have reached the container.)"""
    h0 = _arr(h0_cm, "h0_cm")
    x = _nonneg(x_cm, "x_cm")
    th = _theta_rad(theta_s_deg)
    return _out(h0 - x * np.tan(th))


def variable_h_of_t(h0_cm: Any, t_s: Any, F_in_cm2_s: Any, theta_s_deg: Any) -> float | np.ndarray:
    """Deposition height of a variable-h run against time: h = h0 - sqrt(2 F t tan(theta_s)), cm."""
    h0 = _arr(h0_cm, "h0_cm")
    t = _nonneg(t_s, "t_s")
    F = _nonneg(F_in_cm2_s, "F_in_cm2_s")
    th = _theta_rad(theta_s_deg)
    return _out(h0 - np.sqrt(2.0 * F * t * np.tan(th)))
