"""Fixed-h runs predict variable-h runs (the paper's Fig. 5).

A variable-h run (container at h0 above the floor, slope theta_s, flux F) has,
for a triangular heap, ``h(X) = h0 - X tan(theta_s)`` and
``h(t) = h0 - sqrt(2 F t tan(theta_s))``.  Its transition is predicted where
these curves cross the fixed-h transition curves of the same flux group:

* **X_c**: ``h = a X^2`` (quadratic fit).  ``a X^2 + T X - h0 = 0`` with
  ``T = tan(theta_s)``; the positive root in the cancellation-free form
  ``X = 2 h0 / (T + sqrt(T^2 + 4 a h0))`` (:func:`crossing_x_cm`).
* **X_c from P** (alternative): ``X = P F sqrt(h0 - X T)``, i.e. the same
  quadratic with ``a = 1/(P F)^2``, written ``X = 2 h0 P F / (T P F + sqrt((T P F)^2 + 4 h0))``
  (:func:`crossing_x_P_cm`).
* **t_c**: ``t = b0 + b1 h`` (linear fit).  With ``s = sqrt(t)`` and
  ``k = sqrt(2 F T)``: ``s^2 + B s - C = 0``, ``B = b1 k``,
  ``C = b0 + b1 h0`` (the line's t_c at h0, evaluated in centred form).  The
  physical root is the first time the run reaches the fixed-h line: it exists
  iff ``C > 0`` and is the unique positive root,
  ``s = 2 C / (B + sqrt(B^2 + 4 C))`` for ``B >= 0`` and
  ``s = (-B + sqrt(B^2 + 4 C)) / 2`` for ``B < 0`` (no cancellation either
  way); ``b1 = 0`` gives ``t = b0``.  ``C <= 0`` means the line gives no
  positive t_c at h0: no crossing (:func:`crossing_t_s`).

A crossing beyond the open end of the cell (``X > length_cm``), or at a negative
deposition height, is not a prediction: the result is None with a reason.

Uncertainties: ``uncertainty="delta"`` (default) propagates the fit's standard
errors to first order (implicit differentiation of the quadratics);
``uncertainty="bootstrap"`` draws the fit parameters from their normal
sampling distributions (c = a^-1/2 ~ N(c, se_c); for the line the centred,
uncorrelated pair (t_mean, b1)) with a seeded ``numpy.random.Generator`` and
reports the sample standard deviation of the crossings (None when fewer than
half the draws give a crossing).  No global random state is used.
"""

from __future__ import annotations

import math
import zlib
from dataclasses import dataclass
from typing import Any

import numpy as np

from heaparchive.errors import AnalysisError, InputError

from .fits import GroupFit, LinearFit, QuadFit

__all__ = [
    "VariableRun",
    "Estimate",
    "RunPrediction",
    "UNCERTAINTIES",
    "crossing_x_cm",
    "crossing_x_P_cm",
    "crossing_t_s",
    "predict_x_c",
    "predict_x_c_from_P",
    "predict_t_c",
    "predict_run",
    "run_rng",
]

UNCERTAINTIES = ("delta", "bootstrap", "none")
DEFAULT_LENGTH_CM = 28.0


# --------------------------------------------------------------------------- data


@dataclass(frozen=True)
class VariableRun:
    """A variable-h run: container fixed at h0_cm above the floor.

    Measured values may be None.  ``censored=True``: no transition seen,
    ``X_c_min_cm`` a lower bound.  NaN / non-positive F_in or h0 raise AnalysisError.
    """

    run_id: str
    F_in_cm2_s: float
    h0_cm: float
    theta_s_deg: float | None = None
    X_c_cm: float | None = None
    t_c_s: float | None = None
    censored: bool = False
    X_c_min_cm: float | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.run_id, str) or not self.run_id:
            raise AnalysisError(f"run_id must be a non-empty string, got {self.run_id!r}")
        for name in ("F_in_cm2_s", "h0_cm"):
            v = getattr(self, name)
            try:
                v = float(v)
            except (TypeError, ValueError) as exc:
                raise AnalysisError(f"run {self.run_id!r}: {name} is missing or not a number") from exc
            if not math.isfinite(v) or v <= 0:
                raise AnalysisError(f"run {self.run_id!r}: {name} must be finite and > 0, got {v!r}")
            object.__setattr__(self, name, v)
        for name in ("theta_s_deg", "X_c_cm", "t_c_s", "X_c_min_cm"):
            v = getattr(self, name)
            if v is None:
                continue
            v = float(v)
            if not math.isfinite(v) or v <= 0:
                raise AnalysisError(f"run {self.run_id!r}: {name} must be finite and > 0, got {v!r}")
            object.__setattr__(self, name, v)
        if self.theta_s_deg is not None and self.theta_s_deg >= 90:
            raise AnalysisError(f"run {self.run_id!r}: theta_s_deg must be < 90")


@dataclass(frozen=True)
class Estimate:
    """A predicted value with its standard error.  ``value`` None means no
    prediction; ``reason`` then says why (it may also explain a None stderr)."""

    value: float | None
    stderr: float | None = None
    reason: str | None = None
    h_cm: float | None = None  # deposition height at the crossing


@dataclass(frozen=True)
class RunPrediction:
    run: VariableRun
    group_F_in_cm2_s: float | None
    theta_s_deg: float | None
    theta_s_source: str | None  # "run", "group" or None
    X_c: Estimate
    X_c_from_P: Estimate
    t_c: Estimate
    t_c_triangular: Estimate  # X_c_pred^2 tan(theta_s) / (2 F)

    @property
    def reasons(self) -> list[str]:
        """Why the X_c / t_c predictions (or their stderrs) are missing, labelled."""
        return [f"{label}: {e.reason}" for label, e in (("X_c", self.X_c), ("t_c", self.t_c))
                if e.reason]


# --------------------------------------------------------------------------- closed forms


def _tan(theta_s_deg: Any) -> np.ndarray:
    th = np.asarray(theta_s_deg, dtype=float)
    if np.any((th <= 0) | (th >= 90)):
        raise InputError("theta_s_deg must lie in (0, 90)")
    return np.tan(np.radians(th))


def _out(a):
    a = np.asarray(a)
    return float(a) if a.ndim == 0 else a


def crossing_x_cm(a_cm_1: Any, h0_cm: Any, theta_s_deg: Any) -> float | np.ndarray:
    """Positive root X of a X^2 + tan(theta_s) X - h0 = 0 (cm), vectorised:
    X = 2 h0 / (T + sqrt(T^2 + 4 a h0)).  Requires a >= 0, h0 >= 0."""
    a = np.asarray(a_cm_1, dtype=float)
    h0 = np.asarray(h0_cm, dtype=float)
    if np.any(a < 0) or np.any(h0 < 0):
        raise InputError("crossing_x_cm needs a >= 0 and h0 >= 0")
    T = _tan(theta_s_deg)
    return _out(2.0 * h0 / (T + np.sqrt(T * T + 4.0 * a * h0)))


def crossing_x_P_cm(P_s_cm1_5: Any, F_in_cm2_s: Any, h0_cm: Any, theta_s_deg: Any) -> float | np.ndarray:
    """Root of X = P F sqrt(h0 - X tan(theta_s)) (cm), vectorised, in the form
    X = 2 h0 q / (T q + sqrt((T q)^2 + 4 h0)) with q = P F (stable for q -> 0 and q -> inf)."""
    P = np.asarray(P_s_cm1_5, dtype=float)
    F = np.asarray(F_in_cm2_s, dtype=float)
    h0 = np.asarray(h0_cm, dtype=float)
    if np.any(P < 0) or np.any(F < 0) or np.any(h0 < 0):
        raise InputError("crossing_x_P_cm needs P >= 0, F >= 0 and h0 >= 0")
    T = _tan(theta_s_deg)
    q = P * F
    Tq = T * q
    return _out(2.0 * h0 * q / (Tq + np.sqrt(Tq * Tq + 4.0 * h0)))


def _positive_root(B: float, C: float) -> float | None:
    """Unique positive root of s^2 + B s - C = 0 for C > 0 (None otherwise)."""
    if not (C > 0) or not math.isfinite(B) or not math.isfinite(C):
        return None
    # sqrt(B^2 + 4C) without overflow for huge |B|
    aB = abs(B)
    if aB > 1e150:
        root = aB * math.sqrt(1.0 + 4.0 * C / (aB * aB))
    else:
        root = math.sqrt(B * B + 4.0 * C)
    if B >= 0:
        s = 2.0 * C / (B + root)
    else:
        s = 0.5 * (root - B)
    return s if (math.isfinite(s) and s > 0) else None


def crossing_t_s(line: LinearFit | tuple[float, float], h0_cm: float, F_in_cm2_s: float,
                 theta_s_deg: float) -> tuple[float | None, float | None, str | None]:
    """Where h0 - sqrt(2 F t tan(theta_s)) meets t = b0 + b1 h.

    ``line`` is a :class:`LinearFit` (evaluated in centred form) or ``(b0, b1)``.
    Returns ``(t_s, h_cm at the crossing, None)`` or ``(None, None, reason)``."""
    if F_in_cm2_s <= 0 or not math.isfinite(F_in_cm2_s):
        raise InputError("F_in_cm2_s must be finite and > 0")
    T = float(_tan(theta_s_deg))
    k = math.sqrt(2.0 * F_in_cm2_s * T)
    if isinstance(line, LinearFit):
        b1 = line.slope_s_cm
        C = line.value_s(h0_cm)
    else:
        b0, b1 = float(line[0]), float(line[1])
        C = b0 + b1 * h0_cm
    B = b1 * k
    if not (C > 0):
        return None, None, (f"the fixed-h line gives t_c = {C:.4g} s <= 0 at h0 = {h0_cm:.4g} cm: "
                            "no crossing")
    s = _positive_root(B, C)
    if s is None:
        return None, None, "no real crossing of h(t) with the fixed-h t_c(h) line"
    h_c = h0_cm - k * s
    if h_c < 0:
        return None, None, (f"the crossing lies at h = {h_c:.4g} cm < 0 (heap would reach the "
                            "container first)")
    return s * s, h_c, None


# --------------------------------------------------------------------------- predictions


def run_rng(seed: int, run_id: str) -> np.random.Generator:
    """A Generator that depends only on (seed, run_id): order-independent."""
    return np.random.default_rng([int(seed) & 0xFFFFFFFF, zlib.crc32(run_id.encode("utf-8"))])


def _check_unc(uncertainty: str, n_boot: int) -> None:
    if uncertainty not in UNCERTAINTIES:
        raise InputError(f"uncertainty must be one of {UNCERTAINTIES}, got {uncertainty!r}")
    if uncertainty == "bootstrap" and (not isinstance(n_boot, (int, np.integer)) or n_boot < 2):
        raise InputError(f"n_boot must be an integer >= 2, got {n_boot!r}")


def _check_length(length_cm: float | None) -> float:
    if length_cm is None:
        return math.inf
    L = float(length_cm)
    if not (L > 0):
        raise InputError(f"length_cm must be > 0 (or None for no open end), got {length_cm!r}")
    return L


def _rng(rng) -> np.random.Generator:
    if isinstance(rng, np.random.Generator):
        return rng
    if rng is None:
        return np.random.default_rng(0)
    return np.random.default_rng(rng)


def _beyond(X: float, L: float) -> str:
    return (f"the crossing X = {X:.4g} cm lies beyond the open end ({L:.4g} cm): "
            "the heap reaches the open end before the predicted transition")


def _boot_std(draws: np.ndarray) -> tuple[float | None, str | None]:
    ok = draws[np.isfinite(draws)]
    if ok.size < max(2, draws.size // 2):
        return None, f"bootstrap: only {ok.size} of {draws.size} draws cross"
    return float(np.std(ok, ddof=1)), None


def _x_estimate(X: float, *, dX_dparam: float, param_se: float | None, h0: float, T: float,
                L: float, draws_fn, uncertainty: str, n_boot: int, rng) -> Estimate:
    """The crossing X with its stderr (delta method from dX/dparam and the parameter's
    stderr, or the spread of `draws_fn(generator, n_boot)`), and h at the crossing."""
    if not math.isfinite(X):
        return Estimate(None, None, "non-finite crossing")
    if X > L:
        return Estimate(None, None, _beyond(X, L))
    h_c = max(h0 - X * T, 0.0)
    if uncertainty == "none":
        return Estimate(X, None, None, h_c)
    if uncertainty == "delta":
        if param_se is None:
            return Estimate(X, None, "no stderr (fit without spare degrees of freedom)", h_c)
        se = abs(dX_dparam) * param_se
        return Estimate(X, se if math.isfinite(se) else None, None, h_c)
    draws = draws_fn(_rng(rng), n_boot)
    if draws is None:
        return Estimate(X, None, "no stderr (fit without spare degrees of freedom)", h_c)
    se, why = _boot_std(draws)
    return Estimate(X, se, why, h_c)


def predict_x_c(quad: QuadFit, h0_cm: float, theta_s_deg: float, *,
                length_cm: float | None = DEFAULT_LENGTH_CM, uncertainty: str = "delta",
                n_boot: int = 1000, rng=None) -> Estimate:
    """X_c where h0 - X tan(theta_s) meets the fixed-h curve h = a X^2.

    Delta method: from a X^2 + T X - h0 = 0, dX/da = -X^2 / (2 a X + T)."""
    _check_unc(uncertainty, n_boot)
    L = _check_length(length_cm)
    T = float(_tan(theta_s_deg))
    a = quad.a_cm_1
    X = float(crossing_x_cm(a, h0_cm, theta_s_deg))

    def draws_fn(g: np.random.Generator, n: int):
        if quad.c_stderr is None:
            return None
        c = g.normal(quad.c_cm0_5, quad.c_stderr, n)
        out = np.full(n, np.nan)
        good = c > 0
        out[good] = crossing_x_cm(1.0 / c[good] ** 2, h0_cm, theta_s_deg)
        out[out > L] = np.nan
        return out

    dX_da = X * X / (2.0 * a * X + T)
    return _x_estimate(X, dX_dparam=dX_da, param_se=quad.a_stderr, h0=h0_cm, T=T, L=L, draws_fn=draws_fn,
                       uncertainty=uncertainty, n_boot=n_boot, rng=rng)


def predict_x_c_from_P(P_s_cm1_5: float, P_stderr: float | None, F_in_cm2_s: float,
                       h0_cm: float, theta_s_deg: float, *,
                       length_cm: float | None = DEFAULT_LENGTH_CM, uncertainty: str = "delta",
                       n_boot: int = 1000, rng=None) -> Estimate:
    """X_c solving X = P F sqrt(h0 - X tan(theta_s)) at the run's own flux F.

    Delta method: with q = P F, X^2 = q^2 (h0 - X T) gives
    dX/dP = 2 X^2 / (P (2 X + q^2 T))."""
    _check_unc(uncertainty, n_boot)
    L = _check_length(length_cm)
    if not (P_s_cm1_5 > 0 and math.isfinite(P_s_cm1_5)):
        return Estimate(None, None, f"no usable P ({P_s_cm1_5!r})")
    T = float(_tan(theta_s_deg))
    X = float(crossing_x_P_cm(P_s_cm1_5, F_in_cm2_s, h0_cm, theta_s_deg))
    q = P_s_cm1_5 * F_in_cm2_s

    def draws_fn(g: np.random.Generator, n: int):
        if P_stderr is None:
            return None
        P = g.normal(P_s_cm1_5, P_stderr, n)
        out = np.full(n, np.nan)
        good = P > 0
        out[good] = crossing_x_P_cm(P[good], F_in_cm2_s, h0_cm, theta_s_deg)
        out[out > L] = np.nan
        return out

    dX_dP = 2.0 * X * X / (P_s_cm1_5 * (2.0 * X + q * q * T)) if X > 0 else 0.0
    return _x_estimate(X, dX_dparam=dX_dP, param_se=P_stderr, h0=h0_cm, T=T, L=L, draws_fn=draws_fn,
                       uncertainty=uncertainty, n_boot=n_boot, rng=rng)


def predict_t_c(line: LinearFit, h0_cm: float, F_in_cm2_s: float, theta_s_deg: float, *,
                length_cm: float | None = DEFAULT_LENGTH_CM, uncertainty: str = "delta",
                n_boot: int = 1000, rng=None) -> Estimate:
    """t_c where h0 - sqrt(2 F t tan(theta_s)) meets the fixed-h line t = b0 + b1 h."""
    _check_unc(uncertainty, n_boot)
    L = _check_length(length_cm)
    T = float(_tan(theta_s_deg))
    t, h_c, why = crossing_t_s(line, h0_cm, F_in_cm2_s, theta_s_deg)
    if t is None:
        return Estimate(None, None, why)
    X = (h0_cm - h_c) / T
    if X > L:
        return Estimate(None, None, _beyond(X, L))
    if uncertainty == "none":
        return Estimate(t, None, None, h_c)
    if line.resid_var_s2 is None:
        return Estimate(t, None, "no stderr (t_c(h) line through 2 points)", h_c)
    s = math.sqrt(t)
    k = math.sqrt(2.0 * F_in_cm2_s * T)
    if uncertainty == "delta":
        # implicit derivative of s^2 + b1 k s - b0 - b1 h0 = 0: dt = 2 s / (2 s + b1 k) d(line at h_c)
        denom = 2.0 * s + line.slope_s_cm * k
        var_line = line.value_var_s2(h_c)
        if denom <= 0 or var_line is None:
            return Estimate(t, None, "no stderr (degenerate crossing)", h_c)
        se = 2.0 * s / denom * math.sqrt(var_line)
        return Estimate(t, se if math.isfinite(se) else None, None, h_c)
    g = _rng(rng)
    s2 = line.resid_var_s2
    tm = g.normal(line.t_mean_s, math.sqrt(s2 / line.sum_w), n_boot)
    b1 = g.normal(line.slope_s_cm, math.sqrt(s2 / line.sxx_cm2), n_boot)
    draws = np.full(n_boot, np.nan)
    for i in range(n_boot):
        C = tm[i] + b1[i] * (h0_cm - line.h_mean_cm)
        if not (C > 0):
            continue
        si = _positive_root(b1[i] * k, C)
        if si is None:
            continue
        hc = h0_cm - k * si
        if hc < 0 or (h0_cm - hc) / T > L:
            continue
        draws[i] = si * si
    se, why = _boot_std(draws)
    return Estimate(t, se, why, h_c)


def predict_run(run: VariableRun, group: GroupFit | None, *,
                length_cm: float | None = DEFAULT_LENGTH_CM, uncertainty: str = "delta",
                n_boot: int = 1000, seed: int = 0) -> RunPrediction:
    """All predictions for one variable-h run from its flux group's fits.

    theta_s: the run's own, else the group's mean (``theta_s_source``); without
    either, or without a group, every prediction is None with a reason.  The
    bootstrap generator is :func:`run_rng` ``(seed, run_id)``."""
    _check_unc(uncertainty, n_boot)
    _check_length(length_cm)
    none = lambda why: Estimate(None, None, why)  # noqa: E731
    if group is None:
        why = f"no fixed-h group at F_in = {run.F_in_cm2_s:.4g} cm^2/s"
        return RunPrediction(run, None, run.theta_s_deg, "run" if run.theta_s_deg else None,
                             none(why), none(why), none(why), none(why))
    Fg = group.group.F_in_cm2_s
    if run.theta_s_deg is not None:
        th, src = run.theta_s_deg, "run"
    elif group.theta_s_mean_deg is not None:
        th, src = group.theta_s_mean_deg, "group"
    else:
        why = "no theta_s for the run nor for its fixed-h group"
        return RunPrediction(run, Fg, None, None, none(why), none(why), none(why), none(why))
    kw = dict(length_cm=length_cm, uncertainty=uncertainty, n_boot=n_boot)
    x = predict_x_c(group.quad, run.h0_cm, th, rng=run_rng(seed, run.run_id + "/X"), **kw)
    xp = predict_x_c_from_P(group.P.P_s_cm1_5, group.P.P_stderr, run.F_in_cm2_s, run.h0_cm, th,
                            rng=run_rng(seed, run.run_id + "/XP"), **kw)
    if group.tc_line is None:
        why = next((n[len("no t_c(h) line: "):] for n in group.notes if n.startswith("no t_c(h) line")),
                   "no t_c(h) line for this group")
        t = none(f"no fixed-h t_c(h) line ({why})")
    else:
        t = predict_t_c(group.tc_line, run.h0_cm, run.F_in_cm2_s, th,
                        rng=run_rng(seed, run.run_id + "/T"), **kw)
    if x.value is None:
        ttri = none(x.reason)
    else:
        T = math.tan(math.radians(th))
        tv = x.value ** 2 * T / (2.0 * run.F_in_cm2_s)
        tse = None if x.stderr is None else 2.0 * x.value * T / (2.0 * run.F_in_cm2_s) * x.stderr
        ttri = Estimate(tv, tse, None if tse is not None or uncertainty == "none" else x.reason, x.h_cm)
    return RunPrediction(run, Fg, th, src, x, xp, t, ttri)
