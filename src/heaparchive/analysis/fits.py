"""Fits over fixed-h runs: the prefactor P, the Fig. 5 transition curves, checks.

Estimators (all closed form, no iterative optimiser):

* **P** (model ``X_c = P u`` with ``u = F_in sqrt(h)``, a line through the origin).
  ``weighting="relative"`` (default): weighted least squares with weights
  ``1/u^2``, i.e. a constant *relative* scatter of X_c.  It reduces to
  ``P = mean(P_i)`` with ``P_i = X_c,i / (F_in,i sqrt(h_i))`` and the standard
  error ``s / sqrt(n)``, ``s`` the sample standard deviation of the ``P_i``
  (n - 1 degrees of freedom) -- the paper's "P = 3.27 +- 0.65 (standard error)".
  ``weighting="uniform"``: ordinary least squares through the origin,
  ``P = sum(u X) / sum(u^2)``, stderr ``sqrt(sum(r^2)/(n-1) / sum(u^2))``.
* **Quadratic** ``h = a X_c^2`` (Fig. 5a).  X_c is the measured (noisy) quantity
  and h the controlled one, so the regression is done in the X direction:
  ``X_c = c sqrt(h)`` through the origin with the same weighting as P, then
  ``a = 1 / c^2`` (cm^-1) with ``stderr(a) = 2 stderr(c) / c^3`` (delta method).
* **Line** ``t_c = b0 + b1 h`` (Fig. 5b): least squares in centred form
  (stable for near-equal h), with weights ``1/h^2`` for ``"relative"`` (t_c is
  proportional to h in the model: constant relative scatter) or none for
  ``"uniform"``; residual variance with n - 2 degrees of freedom, full 2x2
  covariance of (b0, b1).

Standard errors need spare degrees of freedom: with too few points they are
``None`` (never NaN).  A zero residual gives a stderr of 0.0.

Flux groups (:func:`group_by_flux`): sort the fluxes ascending; the smallest
opens a group; each next flux joins the current group while
``F <= F_first * (1 + flux_tol)`` (F_first the smallest member of that group),
otherwise it opens a new group.  Every group therefore spans a ratio
``max/min <= 1 + flux_tol``; the result depends only on the multiset of fluxes
(not on input order) and is invariant to a change of units.  Only fixed-h runs
with a transition form groups; censored runs (no transition: ``X_c_min`` lower
bounds) are attached afterwards to the group whose mean flux is nearest in
ratio, if within ``1 + flux_tol``, so they cannot change any point estimate.

Degenerate data raise :class:`~heaparchive.errors.AnalysisError`; bad
arguments (unknown weighting, negative flux_tol) raise
:class:`~heaparchive.errors.InputError`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Iterable, Sequence

import numpy as np

from heaparchive._json import finite_or_none
from heaparchive.errors import AnalysisError, InputError

from .model import t_c_triangular_s

__all__ = [
    "FixedRun",
    "OriginFit",
    "PFit",
    "QuadFit",
    "LinearFit",
    "CensoredCheck",
    "FluxGroup",
    "GroupFit",
    "FitResult",
    "WEIGHTINGS",
    "per_run_P",
    "fit_P",
    "fit_P_runs",
    "fit_quadratic",
    "fit_tc_line",
    "tc_consistency",
    "group_by_flux",
    "group_runs",
    "match_group",
    "check_censored",
    "fit_group",
    "fit_groups",
]

WEIGHTINGS = ("relative", "uniform")


# --------------------------------------------------------------------------- data


def _finite_pos(value, name: str, run_id: str, *, allow_zero: bool = False) -> float:
    if value is None:
        raise AnalysisError(f"run {run_id!r}: {name} is missing")
    try:
        v = float(value)
    except (TypeError, ValueError) as exc:
        raise AnalysisError(f"run {run_id!r}: {name} is not a number ({value!r})") from exc
    if not math.isfinite(v):
        raise AnalysisError(f"run {run_id!r}: {name} is not finite ({v!r})")
    if v < 0 or (v == 0 and not allow_zero):
        raise AnalysisError(f"run {run_id!r}: {name} must be > 0, got {v!r}")
    return v


@dataclass(frozen=True)
class FixedRun:
    """One fixed-h run as the fits see it.

    ``censored=True`` means no transition was seen before the open end (regime
    ``continuous``): ``X_c_cm`` and ``t_c_s`` must then be None and
    ``X_c_min_cm`` gives the lower bound.  Validation happens at construction:
    NaN, missing or non-positive F_in / h / X_c raise AnalysisError.
    """

    run_id: str
    F_in_cm2_s: float
    h_cm: float
    X_c_cm: float | None = None
    t_c_s: float | None = None
    theta_s_deg: float | None = None
    censored: bool = False
    X_c_min_cm: float | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.run_id, str) or not self.run_id:
            raise AnalysisError(f"run_id must be a non-empty string, got {self.run_id!r}")
        rid = self.run_id
        object.__setattr__(self, "F_in_cm2_s", _finite_pos(self.F_in_cm2_s, "F_in_cm2_s", rid))
        object.__setattr__(self, "h_cm", _finite_pos(self.h_cm, "h_cm", rid))
        if self.theta_s_deg is not None:
            th = _finite_pos(self.theta_s_deg, "theta_s_deg", rid)
            if th >= 90.0:
                raise AnalysisError(f"run {rid!r}: theta_s_deg must be < 90, got {th!r}")
            object.__setattr__(self, "theta_s_deg", th)
        if self.censored:
            if self.X_c_cm is not None or self.t_c_s is not None:
                raise AnalysisError(f"run {rid!r}: a censored run has no X_c/t_c (only X_c_min_cm)")
            object.__setattr__(self, "X_c_min_cm",
                               _finite_pos(self.X_c_min_cm, "X_c_min_cm", rid))
        else:
            object.__setattr__(self, "X_c_cm", _finite_pos(self.X_c_cm, "X_c_cm", rid))
            if self.t_c_s is not None:
                object.__setattr__(self, "t_c_s", _finite_pos(self.t_c_s, "t_c_s", rid))

    @property
    def P_s_cm1_5(self) -> float | None:
        """X_c / (F_in sqrt(h)); None for a censored run."""
        if self.censored:
            return None
        return self.X_c_cm / (self.F_in_cm2_s * math.sqrt(self.h_cm))

    @property
    def P_min_s_cm1_5(self) -> float | None:
        """Lower bound X_c_min / (F_in sqrt(h)) for a censored run, else None."""
        if not self.censored:
            return None
        return self.X_c_min_cm / (self.F_in_cm2_s * math.sqrt(self.h_cm))


def _sort_key(r: FixedRun):
    return (r.F_in_cm2_s, r.h_cm, r.run_id)


# --------------------------------------------------------------------------- results


@dataclass(frozen=True)
class OriginFit:
    """y = k x through the origin."""

    k: float
    k_stderr: float | None
    n: int
    weighting: str
    residuals: tuple[float, ...]  # y - k x, in the order given


@dataclass(frozen=True)
class PFit:
    """Fitted prefactor P (s/cm^1.5) of X_c = P F_in sqrt(h)."""

    P_s_cm1_5: float
    P_stderr: float | None
    n: int
    weighting: str
    P_per_run: tuple[float, ...]
    residuals_cm: tuple[float, ...]  # X_c - P F sqrt(h)


@dataclass(frozen=True)
class QuadFit:
    """h = a X_c^2 (a in cm^-1), fitted as X_c = c sqrt(h) (c = a^-1/2, cm^0.5)."""

    a_cm_1: float
    a_stderr: float | None
    c_cm0_5: float
    c_stderr: float | None
    n: int
    weighting: str
    residuals_cm: tuple[float, ...]    # X_c - c sqrt(h)
    residuals_h_cm: tuple[float, ...]  # h - a X_c^2


@dataclass(frozen=True)
class LinearFit:
    """t_c = b0 + b1 h, (weighted) least squares in centred form.

    ``h_mean_cm``/``t_mean_s`` are the weighted means, ``sxx_cm2`` the weighted
    sum of squares about h_mean, ``sum_w`` the sum of the (normalised) weights;
    the weighted means t_mean and the slope b1 are uncorrelated."""

    intercept_s: float
    slope_s_cm: float
    intercept_stderr: float | None
    slope_stderr: float | None
    cov: tuple[tuple[float, float], tuple[float, float]] | None
    n: int
    weighting: str
    h_mean_cm: float
    t_mean_s: float
    sxx_cm2: float
    sum_w: float
    resid_var_s2: float | None
    residuals_s: tuple[float, ...]

    def value_s(self, h_cm: float) -> float:
        """b0 + b1 h in centred form."""
        return self.t_mean_s + self.slope_s_cm * (h_cm - self.h_mean_cm)

    def value_var_s2(self, h_cm: float) -> float | None:
        """Variance of the fitted line at h: s^2 (1/sum_w + (h - h_mean)^2 / Sxx)."""
        if self.resid_var_s2 is None:
            return None
        d = h_cm - self.h_mean_cm
        return self.resid_var_s2 * (1.0 / self.sum_w + d * d / self.sxx_cm2)

    @property
    def t_mean_stderr(self) -> float | None:
        return None if self.resid_var_s2 is None else math.sqrt(self.resid_var_s2 / self.sum_w)


@dataclass(frozen=True)
class CensoredCheck:
    """A censored run's bound against the fit: consistent when X_c_pred >= X_c_min."""

    run_id: str
    F_in_cm2_s: float
    h_cm: float
    X_c_min_cm: float
    X_c_pred_cm: float | None
    consistent: bool | None
    P_source: str | None  # "group", "overall" or None


@dataclass(frozen=True)
class FluxGroup:
    """Fixed-h runs with a transition whose fluxes lie within flux_tol, plus the
    censored runs attached to it."""

    F_in_cm2_s: float  # mean flux of the members with a transition
    F_min_cm2_s: float
    F_max_cm2_s: float
    runs: tuple[FixedRun, ...]
    censored: tuple[FixedRun, ...] = ()


@dataclass(frozen=True)
class GroupFit:
    group: FluxGroup
    P: PFit
    quad: QuadFit
    tc_line: LinearFit | None
    tc_ratio: tuple[float | None, ...]  # per run in group.runs order
    censored_checks: tuple[CensoredCheck, ...]
    theta_s_mean_deg: float | None
    notes: tuple[str, ...] = ()


@dataclass(frozen=True)
class FitResult:
    groups: tuple[GroupFit, ...]
    overall: PFit
    unassigned_censored: tuple[CensoredCheck, ...]
    notes: tuple[str, ...] = field(default=())

    @property
    def n_censored(self) -> int:
        return sum(len(g.censored_checks) for g in self.groups) + len(self.unassigned_censored)

    @property
    def n_censored_consistent(self) -> int:
        checks = [c for g in self.groups for c in g.censored_checks] + list(self.unassigned_censored)
        return sum(1 for c in checks if c.consistent)


# --------------------------------------------------------------------------- primitive fits


def _check_weighting(weighting: str) -> None:
    if weighting not in WEIGHTINGS:
        raise InputError(f"weighting must be one of {WEIGHTINGS}, got {weighting!r}")


def _as_data(x, name: str, *, positive: bool = True) -> np.ndarray:
    try:
        a = np.asarray(x, dtype=float).reshape(-1)
    except (TypeError, ValueError) as exc:
        raise AnalysisError(f"{name}: not an array of numbers") from exc
    if not np.all(np.isfinite(a)):
        raise AnalysisError(f"{name} contains NaN or inf")
    if positive and np.any(a <= 0):
        raise AnalysisError(f"{name} must be > 0 (got {a[a <= 0][0]!r})")
    return a


def _fit_origin(x: np.ndarray, y: np.ndarray, weighting: str, what: str) -> OriginFit:
    """y = k x through the origin; x > 0, y > 0 validated by the caller."""
    _check_weighting(weighting)
    n = x.size
    if n == 0:
        raise AnalysisError(f"{what}: no data points")
    if weighting == "relative":
        ratios = y / x
        k = float(np.mean(ratios))
        if n >= 2:
            se = float(np.std(ratios, ddof=1) / math.sqrt(n))
        else:
            se = None
    else:
        # scale to avoid overflow of x^2 for extreme units
        sx = float(np.max(x))
        xs = x / sx
        k = float(np.sum(xs * y) / np.sum(xs * xs)) / sx
        if n >= 2:
            r = y - k * x
            s2 = float(np.sum(r * r)) / (n - 1)
            se = math.sqrt(s2 / float(np.sum(xs * xs))) / sx
        else:
            se = None
    resid = tuple(float(v) for v in (y - k * x))
    if not math.isfinite(k) or k <= 0:
        raise AnalysisError(f"{what}: fit gave a non-finite or non-positive slope ({k!r})")
    return OriginFit(k=k, k_stderr=finite_or_none(se), n=n, weighting=weighting, residuals=resid)


def per_run_P(F_in_cm2_s, h_cm, X_c_cm) -> np.ndarray:
    """P_i = X_c,i / (F_in,i sqrt(h_i)), s/cm^1.5, vectorised."""
    F = _as_data(F_in_cm2_s, "F_in_cm2_s")
    h = _as_data(h_cm, "h_cm")
    X = _as_data(X_c_cm, "X_c_cm")
    try:
        F, h, X = np.broadcast_arrays(F, h, X)
    except ValueError as exc:
        raise AnalysisError("F_in_cm2_s, h_cm and X_c_cm have incompatible lengths") from exc
    return X / (F * np.sqrt(h))


def fit_P(F_in_cm2_s, h_cm, X_c_cm, *, weighting: str = "relative") -> PFit:
    """Fit X_c = P F_in sqrt(h) (see the module docstring for the estimator)."""
    _check_weighting(weighting)
    F = _as_data(F_in_cm2_s, "F_in_cm2_s")
    h = _as_data(h_cm, "h_cm")
    X = _as_data(X_c_cm, "X_c_cm")
    if not (F.size == h.size == X.size):
        raise AnalysisError("F_in_cm2_s, h_cm and X_c_cm must have the same length")
    if F.size == 0:
        raise AnalysisError("fit of P: no fixed-h runs with a transition")
    u = F * np.sqrt(h)
    f = _fit_origin(u, X, weighting, "fit of P")
    return PFit(P_s_cm1_5=f.k, P_stderr=f.k_stderr, n=f.n, weighting=weighting,
                P_per_run=tuple(float(v) for v in X / u), residuals_cm=f.residuals)


def fit_P_runs(runs: Iterable[FixedRun], *, weighting: str = "relative") -> PFit:
    """:func:`fit_P` over the non-censored runs, taken in (F, h, run_id) order."""
    pts = sorted((r for r in runs if not r.censored), key=_sort_key)
    if not pts:
        raise AnalysisError("fit of P: no fixed-h runs with a transition")
    return fit_P([r.F_in_cm2_s for r in pts], [r.h_cm for r in pts],
                 [r.X_c_cm for r in pts], weighting=weighting)


def fit_quadratic(h_cm, X_c_cm, *, weighting: str = "relative") -> QuadFit:
    """Fit the fixed-h transition curve h = a X_c^2 (a through the origin) as
    X_c = c sqrt(h), a = 1/c^2.  One point gives a with stderr None."""
    _check_weighting(weighting)
    h = _as_data(h_cm, "h_cm")
    X = _as_data(X_c_cm, "X_c_cm")
    if h.size != X.size:
        raise AnalysisError("h_cm and X_c_cm must have the same length")
    if h.size == 0:
        raise AnalysisError("quadratic fit h = a X_c^2: no points")
    f = _fit_origin(np.sqrt(h), X, weighting, "quadratic fit h = a X_c^2")
    c = f.k
    a = 1.0 / (c * c)
    a_se = None if f.k_stderr is None else 2.0 * f.k_stderr / c ** 3
    if not math.isfinite(a) or a <= 0:
        raise AnalysisError(f"quadratic fit h = a X_c^2 gave a non-finite a ({a!r})")
    return QuadFit(a_cm_1=a, a_stderr=finite_or_none(a_se), c_cm0_5=c, c_stderr=f.k_stderr,
                   n=f.n, weighting=weighting, residuals_cm=f.residuals,
                   residuals_h_cm=tuple(float(v) for v in (h - a * X * X)))


def fit_tc_line(h_cm, t_c_s, *, weighting: str = "relative") -> LinearFit:
    """Least squares t_c = b0 + b1 h.

    ``weighting="relative"``: weights 1/h^2 (constant relative scatter, t_c being
    proportional to h in the model; the weights come from the controlled h, not
    from the noisy t_c, so they add no bias).  ``"uniform"``: ordinary least
    squares.  Residual variance with n - 2 degrees of freedom.  Needs >= 2
    points with distinct h (AnalysisError otherwise); with exactly 2 points the
    line is exact and all stderrs/cov are None."""
    _check_weighting(weighting)
    h = _as_data(h_cm, "h_cm")
    t = _as_data(t_c_s, "t_c_s")
    if h.size != t.size:
        raise AnalysisError("h_cm and t_c_s must have the same length")
    n = h.size
    if n < 2:
        raise AnalysisError(f"linear fit t_c(h) needs at least 2 runs with t_c, got {n}")
    if float(np.ptp(h)) <= 1e-12 * float(np.max(np.abs(h))):
        raise AnalysisError("linear fit t_c(h): all fixed-h runs have the same h; the slope is undefined")
    if weighting == "relative":
        w = (np.min(h) / h) ** 2  # 1/h^2, normalised to max 1
    else:
        w = np.ones_like(h)
    sw = float(np.sum(w))
    hm = float(np.sum(w * h) / sw)
    tm = float(np.sum(w * t) / sw)
    dh = h - hm
    sxx = float(np.sum(w * dh * dh))
    if not (sxx > 0 and math.isfinite(sxx)):
        raise AnalysisError("linear fit t_c(h): h values too close to define a slope")
    b1 = float(np.sum(w * dh * (t - tm)) / sxx)
    b0 = tm - b1 * hm
    resid = t - (tm + b1 * dh)
    if n > 2:
        s2 = float(np.sum(w * resid * resid)) / (n - 2)
        v11 = s2 / sxx
        v00 = s2 * (1.0 / sw + hm * hm / sxx)
        v01 = -hm * s2 / sxx
        cov = ((v00, v01), (v01, v11))
        se0, se1 = math.sqrt(v00), math.sqrt(v11)
    else:
        s2 = None
        cov = None
        se0 = se1 = None
    vals = [b0, b1] + ([v00, v01, v11] if cov else [])
    if not all(math.isfinite(v) for v in vals):
        raise AnalysisError("linear fit t_c(h): non-finite result (h values too close?)")
    return LinearFit(intercept_s=b0, slope_s_cm=b1, intercept_stderr=se0, slope_stderr=se1,
                     cov=cov, n=n, weighting=weighting, h_mean_cm=hm, t_mean_s=tm, sxx_cm2=sxx,
                     sum_w=sw, resid_var_s2=s2, residuals_s=tuple(float(v) for v in resid))


def tc_consistency(runs: Sequence[FixedRun]) -> list[float | None]:
    """Per run: measured t_c / (X_c^2 tan(theta_s) / (2 F_in)); None when t_c or
    theta_s is missing or the run is censored.  1.0 means a triangular heap."""
    out: list[float | None] = []
    for r in runs:
        if r.censored or r.t_c_s is None or r.theta_s_deg is None:
            out.append(None)
            continue
        tri = float(t_c_triangular_s(r.X_c_cm, r.theta_s_deg, r.F_in_cm2_s))
        out.append(finite_or_none(r.t_c_s / tri) if tri > 0 else None)
    return out


# --------------------------------------------------------------------------- grouping


def _check_tol(flux_tol: float) -> float:
    try:
        tol = float(flux_tol)
    except (TypeError, ValueError) as exc:
        raise InputError(f"flux_tol must be a number, got {flux_tol!r}") from exc
    if not math.isfinite(tol) or tol < 0:
        raise InputError(f"flux_tol must be a finite number >= 0, got {flux_tol!r}")
    return tol


def group_by_flux(F_in_cm2_s, flux_tol: float = 0.15) -> list[np.ndarray]:
    """Indices of the groups (see the module docstring), groups in ascending flux,
    indices inside a group in ascending flux (stable for ties)."""
    tol = _check_tol(flux_tol)
    F = _as_data(F_in_cm2_s, "F_in_cm2_s")
    order = np.argsort(F, kind="stable")
    groups: list[list[int]] = []
    first = None
    for i in order:
        if first is not None and F[i] <= first * (1.0 + tol):
            groups[-1].append(int(i))
        else:
            groups.append([int(i)])
            first = F[i]
    return [np.asarray(g, dtype=int) for g in groups]


def match_group(F_in_cm2_s: float, group_fluxes: Sequence[float], flux_tol: float) -> int | None:
    """Index of the group flux nearest to F in ratio (max/min), if that ratio is
    <= 1 + flux_tol; ties go to the smaller flux.  None when none is close enough."""
    tol = _check_tol(flux_tol)
    best, best_ratio = None, math.inf
    for j, Fg in enumerate(group_fluxes):
        ratio = max(F_in_cm2_s, Fg) / min(F_in_cm2_s, Fg)
        if ratio < best_ratio or (ratio == best_ratio and best is not None and Fg < group_fluxes[best]):
            best, best_ratio = j, ratio
    if best is None or best_ratio > 1.0 + tol * (1 + 1e-12):
        return None
    return best


def group_runs(runs: Iterable[FixedRun], flux_tol: float = 0.15) -> tuple[list[FluxGroup], list[FixedRun]]:
    """Group the runs with a transition by flux, attach the censored ones.

    Returns (groups in ascending flux, censored runs that match no group).
    Members of a group are listed by (h, F, run_id)."""
    runs = list(runs)
    ids = [r.run_id for r in runs]
    if len(set(ids)) != len(ids):
        dup = sorted({i for i in ids if ids.count(i) > 1})
        raise InputError(f"duplicate run_id(s): {', '.join(dup)}")
    pts = sorted((r for r in runs if not r.censored), key=_sort_key)
    cens = sorted((r for r in runs if r.censored), key=_sort_key)
    groups: list[FluxGroup] = []
    if pts:
        for idx in group_by_flux([r.F_in_cm2_s for r in pts], flux_tol):
            # members listed by (h, F, run_id): readable, and fixed for a given set of runs
            members = tuple(sorted((pts[i] for i in idx), key=lambda r: (r.h_cm, r.F_in_cm2_s, r.run_id)))
            Fs = [m.F_in_cm2_s for m in members]
            groups.append(FluxGroup(F_in_cm2_s=float(np.mean(Fs)), F_min_cm2_s=min(Fs),
                                    F_max_cm2_s=max(Fs), runs=members))
    attached: list[list[FixedRun]] = [[] for _ in groups]
    loose: list[FixedRun] = []
    fluxes = [g.F_in_cm2_s for g in groups]
    for r in cens:
        j = match_group(r.F_in_cm2_s, fluxes, flux_tol)
        if j is None:
            loose.append(r)
        else:
            attached[j].append(r)
    groups = [FluxGroup(g.F_in_cm2_s, g.F_min_cm2_s, g.F_max_cm2_s, g.runs, tuple(a))
              for g, a in zip(groups, attached)]
    return groups, loose


def check_censored(censored: Iterable[FixedRun], P_s_cm1_5: float | None, *,
                   P_source: str | None = None) -> list[CensoredCheck]:
    """Compare each censored run's bound with X_c_pred = P F_in sqrt(h)."""
    out = []
    for r in censored:
        if not r.censored:
            raise AnalysisError(f"run {r.run_id!r} is not censored")
        if P_s_cm1_5 is None:
            pred, ok, src = None, None, None
        else:
            pred = float(P_s_cm1_5 * r.F_in_cm2_s * math.sqrt(r.h_cm))
            pred = finite_or_none(pred)
            ok = None if pred is None else bool(pred >= r.X_c_min_cm)
            src = P_source
        out.append(CensoredCheck(run_id=r.run_id, F_in_cm2_s=r.F_in_cm2_s, h_cm=r.h_cm,
                                 X_c_min_cm=r.X_c_min_cm, X_c_pred_cm=pred, consistent=ok,
                                 P_source=src))
    return out


def fit_group(group: FluxGroup, *, weighting: str = "relative") -> GroupFit:
    """All fits for one flux group.  The t_c(h) line is None (with a note) when
    fewer than 2 runs have t_c or all their h are equal."""
    runs = group.runs
    if not runs:
        raise AnalysisError("flux group without runs with a transition")
    notes: list[str] = []
    P = fit_P([r.F_in_cm2_s for r in runs], [r.h_cm for r in runs], [r.X_c_cm for r in runs],
              weighting=weighting)
    quad = fit_quadratic([r.h_cm for r in runs], [r.X_c_cm for r in runs], weighting=weighting)
    if P.P_stderr is None:
        notes.append("one fixed-h run: no stderr for P and a")
    with_t = [r for r in runs if r.t_c_s is not None]
    line = None
    try:
        line = fit_tc_line([r.h_cm for r in with_t], [r.t_c_s for r in with_t], weighting=weighting)
        if line.cov is None:
            notes.append("t_c(h) line through exactly 2 runs: no stderr")
    except AnalysisError as exc:
        notes.append(f"no t_c(h) line: {exc}")
    ths = [r.theta_s_deg for r in runs if r.theta_s_deg is not None]
    checks = check_censored(group.censored, P.P_s_cm1_5, P_source="group")
    return GroupFit(group=group, P=P, quad=quad, tc_line=line,
                    tc_ratio=tuple(tc_consistency(runs)), censored_checks=tuple(checks),
                    theta_s_mean_deg=float(np.mean(ths)) if ths else None, notes=tuple(notes))


def fit_groups(runs: Iterable[FixedRun], *, flux_tol: float = 0.15,
               weighting: str = "relative") -> FitResult:
    """Group by flux and fit every group, plus the overall P over all runs with a
    transition.  AnalysisError when no run has a transition."""
    _check_weighting(weighting)
    runs = list(runs)
    if not runs:
        raise AnalysisError("no fixed-h runs to fit")
    groups, loose = group_runs(runs, flux_tol)
    if not groups:
        raise AnalysisError("no fixed-h run has a transition (all are censored): P cannot be fitted")
    overall = fit_P_runs(runs, weighting=weighting)
    fits = tuple(fit_group(g, weighting=weighting) for g in groups)
    loose_checks = tuple(check_censored(loose, overall.P_s_cm1_5, P_source="overall"))
    notes = []
    if loose:
        notes.append("censored run(s) with no fixed-h group at their flux, checked against the overall P: "
                     + ", ".join(r.run_id for r in loose))
    return FitResult(groups=fits, overall=overall, unassigned_censored=loose_checks,
                     notes=tuple(notes))
