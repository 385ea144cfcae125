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
* **t_c**: the model's t_c(h) line through the origin, ``t = (kappa P)^2 F h``
  with P the prefactor in use and kappa the group's t link (:mod:`.run_law`:
  the censored P whenever the group has censored runs).  With ``s = sqrt(t)``
  and ``k = sqrt(2 F T)``: ``s^2 + B s - C = 0``, ``B = b k``, ``C = b h0``,
  ``b = (kappa P)^2 F``; the crossing always exists, at 0 < h < h0
  (:func:`crossing_t_origin`).  :func:`predict_t_c` keeps the crossing with a
  free line ``t = b0 + b1 h`` (:func:`crossing_t_s`: it exists iff
  ``b0 + b1 h0 > 0``), the paper's Fig. 5b fit, which ``compare`` reports per
  group but no longer predicts from: its intercept, 0 in the model, costs a
  degree of freedom that 3 or 4 runs cannot spare.

Flux scaling (``flux_scaling``): a group holds runs whose fluxes differ by up
to ``flux_tol``, and X_c is proportional to F_in, so the group's curves are
used at the variable-h run's own flux: ``X = P F_run sqrt(h)`` (P the group's
fit of X_c/(F_in sqrt(h)), i.e. "X_c from P" above) and ``t = (kappa P)^2
F_run h`` (``"per-flux"``, the default).  ``"group"`` uses the curves at the
group's mean flux in place of the run's (a run 14 % above its group's flux,
inside the default tolerance, is predicted 6-10 % short in X_c; at the default
0.15 a run can lie at most 1 - 1/1.15 = 13 % below a group's flux).
Prediction intervals for the new run: :mod:`.predict_interval`.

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

import numpy as np

from heaparchive.errors import AnalysisError, InputError

from .crossings import _positive_root, _tan, crossing_t_origin, crossing_t_s, crossing_x_cm, crossing_x_P_cm
from .fits import GroupFit, LinearFit, QuadFit, Setup
from .predict_interval import Interval, t_interval, x_interval
from .run_law import RunLaw, run_law

__all__ = [
    "VariableRun",
    "Estimate",
    "RunPrediction",
    "UNCERTAINTIES",
    "FLUX_SCALINGS",
    "crossing_x_cm",
    "crossing_x_P_cm",
    "crossing_t_s",
    "predict_x_c",
    "predict_x_c_from_P",
    "predict_t_c",
    "predict_t_c_law",
    "predict_run",
    "run_rng",
]

UNCERTAINTIES = ("delta", "bootstrap", "none")
FLUX_SCALINGS = ("per-flux", "group")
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
    setup: Setup | None = None
    h_c_meas_cm: float | None = None  # measured deposition height at the transition
    theta_s_stderr_deg: float | None = None  # the run's own theta_s stderr (None: unknown)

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
        if self.theta_s_stderr_deg is not None:
            v = float(self.theta_s_stderr_deg)
            object.__setattr__(self, "theta_s_stderr_deg", v if math.isfinite(v) and v >= 0 else None)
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
    flux_scaling: str = "per-flux"
    X_c_interval: Interval = Interval()  # LEVEL prediction interval for a new run
    t_c_interval: Interval = Interval()
    law: RunLaw | None = None  # the P in use (censored or not), the t link, theta's uncertainty

    @property
    def reasons(self) -> list[str]:
        """Why the X_c / t_c predictions (or their stderrs) are missing, labelled."""
        return [f"{label}: {e.reason}" for label, e in (("X_c", self.X_c), ("t_c", self.t_c))
                if e.reason]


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


def predict_t_c_law(law: RunLaw, h0_cm: float, *, length_cm: float | None = DEFAULT_LENGTH_CM,
                    uncertainty: str = "delta", n_boot: int = 1000, rng=None) -> Estimate:
    """t_c where h0 - sqrt(2 F t tan(theta_s)) meets the law's line through the origin
    t = (kappa P)^2 F h (:mod:`.run_law`).  Stderr: that of r = kappa P, r's relative
    stderr sqrt((P_sem/P)^2 + (kappa_sem/kappa)^2), by the delta method or by normal draws."""
    _check_unc(uncertainty, n_boot)
    L = _check_length(length_cm)
    r, F, Fh, th = law.r, law.F, law.F_h, law.theta_deg
    if r is None:
        return Estimate(None, None, f"no t_c link: {law.kappa_n} fixed-h run(s) with t_c (2 needed)")
    t, h_c, X = (float(v) for v in crossing_t_origin(r * r * F, h0_cm, Fh, th))
    if X > L:
        return Estimate(None, None, _beyond(X, L))
    if uncertainty == "none":
        return Estimate(t, None, None, h_c)
    if law.P_sem is None:
        return Estimate(t, None, "no stderr (fit without spare degrees of freedom)", h_c)
    se_r = r * math.hypot(law.P_sem / law.P, law.kappa_sem / law.kappa)
    if uncertainty == "delta":
        dr = 1e-6 * r
        dt = (crossing_t_origin((r + dr) ** 2 * F, h0_cm, Fh, th)[0]
              - crossing_t_origin((r - dr) ** 2 * F, h0_cm, Fh, th)[0]) / (2 * dr)
        return Estimate(t, abs(dt) * se_r, None, h_c)
    rs = _rng(rng).normal(r, se_r, n_boot)
    draws = np.full(n_boot, np.nan)
    ok = rs > 0
    tt, _, XX = crossing_t_origin(rs[ok] ** 2 * F, h0_cm, Fh, th)
    draws[ok] = np.where(np.asarray(XX) > L, np.nan, tt)
    se, why = _boot_std(draws)
    return Estimate(t, se, why, h_c)


def _t_triangular(x: Estimate, th: float, F: float, uncertainty: str) -> Estimate:
    """X_c_pred^2 tan(theta_s) / (2 F) with its delta-method stderr."""
    if x.value is None:
        return Estimate(None, None, x.reason)
    T = math.tan(math.radians(th))
    tv = x.value ** 2 * T / (2.0 * F)
    tse = None if x.stderr is None else 2.0 * x.value * T / (2.0 * F) * x.stderr
    return Estimate(tv, tse, None if tse is not None or uncertainty == "none" else x.reason, x.h_cm)


def predict_run(run: VariableRun, group: GroupFit | None, *,
                length_cm: float | None = DEFAULT_LENGTH_CM, uncertainty: str = "delta",
                n_boot: int = 1000, seed: int = 0, flux_scaling: str = "per-flux") -> RunPrediction:
    """All predictions for one variable-h run from its flux group's fits.

    ``flux_scaling`` "per-flux" (default): the group's curves at the run's own
    flux (X_c/F_in = P sqrt(h), t_c/F_in = b0' + b1' h); "group": the group's
    curves as fitted, at the group's mean flux.  theta_s: the run's own, else
    the group's mean (``theta_s_source``); without either, or without a group,
    every prediction is None with a reason.  The bootstrap generator is
    :func:`run_rng` ``(seed, run_id)``."""
    _check_unc(uncertainty, n_boot)
    _check_length(length_cm)
    if flux_scaling not in FLUX_SCALINGS:
        raise InputError(f"flux_scaling must be one of {FLUX_SCALINGS}, got {flux_scaling!r}")
    none = lambda why: Estimate(None, None, why)  # noqa: E731
    if group is None:
        why = f"no fixed-h group at F_in = {run.F_in_cm2_s:.4g} cm^2/s"
        return RunPrediction(run, None, run.theta_s_deg, "run" if run.theta_s_deg else None,
                             none(why), none(why), none(why), none(why), flux_scaling,
                             Interval(reason=why), Interval(reason=why))
    Fg = group.group.F_in_cm2_s
    law = run_law(run, group, flux_scaling)
    th, src = law.theta_deg, law.theta_source
    if th is None:
        why = "no theta_s for the run nor for its fixed-h group"
        return RunPrediction(run, Fg, None, None, none(why), none(why), none(why), none(why), flux_scaling,
                             Interval(reason=why), Interval(reason=why), law)
    kw = dict(length_cm=length_cm, uncertainty=uncertainty, n_boot=n_boot)
    xp = predict_x_c_from_P(law.P, law.P_sem, run.F_in_cm2_s, run.h0_cm, th,
                            rng=run_rng(seed, run.run_id + "/XP"), **kw)
    if flux_scaling == "group" and law.source != "censored":
        x = predict_x_c(group.quad, run.h0_cm, th, rng=run_rng(seed, run.run_id + "/X"), **kw)
    elif flux_scaling == "group":
        x = predict_x_c_from_P(law.P, law.P_sem, Fg, run.h0_cm, th, rng=run_rng(seed, run.run_id + "/X"), **kw)
    else:
        x = xp
    t = predict_t_c_law(law, run.h0_cm, rng=run_rng(seed, run.run_id + "/T"), **kw)
    L = math.inf if length_cm is None else float(length_cm)
    ti = t_interval(law, run.h0_cm, L) if law.r is not None else Interval(reason=t.reason)
    return RunPrediction(run, Fg, th, src, x, xp, t, _t_triangular(x, th, run.F_in_cm2_s, uncertainty),
                         flux_scaling, x_interval(law, run.h0_cm, L), ti, law)
