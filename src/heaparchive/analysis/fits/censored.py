"""P with the censored fixed-h runs as lower bounds: a censored (Tobit-like) likelihood.

A run with no transition before the open end (regime ``continuous``) says
only ``X_c > X_c_min``, i.e. ``P_j > P_min,j = X_c_min / (F sqrt(h))``.  Dropping
those runs biases P low when the long-X_c runs are the ones cut off.  The model:
``P_i ~ N(mu, sigma^2)`` (the run-to-run scatter on P, the law of
``X_c = P F sqrt(h) (1 + eps)``); a run with a transition contributes the
density, a censored run the survival function ``1 - Phi((P_min - mu) / sigma)``.
The maximum is found by EM (monotone, no optimiser library): the E-step
replaces a bound by ``E[P | P > b] = mu + sigma lambda``, ``lambda =
phi(a) / (1 - Phi(a))``, ``a = (b - mu) / sigma``, and ``E[P^2 | P > b] = mu^2
+ sigma^2 + sigma lambda (b + mu)``; the M-step takes their mean and variance.
``mu_sem`` comes from the observed information (numerical Hessian of the
log-likelihood in (mu, log sigma)).

Small samples: the maximum-likelihood spread divides by n (``P_sd_ml``: 23-31 %
low at n = 3-4), and +- 1.96 observed-information stderrs cover far less than
95 % there.  What the predictions use is corrected as for an uncensored sample:
``P_sd = sigma_ml sqrt(n / (n - 1))`` (n all runs, bounds included: exactly the
ddof-1 SD when nothing is censored), ``P_sem`` the observed-information stderr
times the same factor, and the interval ``mu -+ t_k P_sem`` (``P_lo``,
``P_hi``), k = the runs with a transition less one (a bound tells less than a
value; exactly the t interval of a mean when nothing is censored).  Their
coverage is measured by ``heaparchive study intervals`` (docs/definitions.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from heaparchive.errors import AnalysisError

from .stats import LEVEL, norm_pdf, norm_sf, t_quantile

__all__ = ["CensoredPFit", "fit_P_censored"]


@dataclass(frozen=True)
class CensoredPFit:
    """The censored-likelihood P: mean mu (s/cm^1.5), its stderr and the spread, small-sample
    corrected (module docstring); the maximum-likelihood spread apart."""

    P_s_cm1_5: float
    P_sem: float | None
    P_sd: float
    n_runs: int  # with a transition
    n_censored: int  # lower bounds used
    iterations: int
    P_sd_ml: float | None = None  # the maximum-likelihood spread (divisor n)

    @property
    def dof(self) -> int:
        """For Student's t: the runs with a transition less one (a bound carries less than a value)."""
        return max(self.n_runs - 1, 1)

    @property
    def interval(self) -> tuple[float | None, float | None]:
        """mu -+ t_{n-1} P_sem: the LEVEL confidence interval of the mean P."""
        if self.P_sem is None:
            return None, None
        half = t_quantile(0.5 + LEVEL / 2.0, self.dof) * self.P_sem
        return self.P_s_cm1_5 - half, self.P_s_cm1_5 + half


def _mills(a: np.ndarray) -> np.ndarray:
    """phi(a) / (1 - Phi(a)), with its asymptote far in the tail."""
    sf = norm_sf(a)
    big = a > 30
    return np.where(big, a + 1.0 / np.maximum(a, 1.0), norm_pdf(a) / np.where(big, 1.0, sf))


def _loglik(mu: float, log_sd: float, P: np.ndarray, b: np.ndarray) -> float:
    sd = math.exp(log_sd)
    z = (P - mu) / sd
    out = float(np.sum(-0.5 * z * z - log_sd - 0.5 * math.log(2 * math.pi)))
    if b.size:
        out += float(np.sum(np.log(np.maximum(norm_sf((b - mu) / sd), 1e-300))))
    return out


def _sem(mu: float, sd: float, P: np.ndarray, b: np.ndarray) -> float | None:
    """sqrt of the (mu, mu) entry of the inverse observed information."""
    x0 = np.array([mu, math.log(sd)])
    hs = np.array([1e-4 * max(sd, 1e-12), 1e-4])
    H = np.empty((2, 2))
    for i in range(2):
        for j in range(2):
            def f(di, dj):
                x = x0.copy()
                x[i] += di * hs[i]
                x[j] += dj * hs[j]
                return _loglik(x[0], x[1], P, b)
            H[i, j] = (f(1, 1) - f(1, -1) - f(-1, 1) + f(-1, -1)) / (4 * hs[i] * hs[j])
    try:
        cov = np.linalg.inv(-H)
    except np.linalg.LinAlgError:
        return None
    v = float(cov[0, 0])
    return math.sqrt(v) if v > 0 and math.isfinite(v) else None


def fit_P_censored(P_obs, P_min, *, tol: float = 1e-10, max_iter: int = 5000) -> CensoredPFit:
    """Maximum-likelihood (mu, sigma) of P from observed P_i and lower bounds P_min,j.
    Needs at least 2 runs with a transition and a non-zero spread among them."""
    P = np.asarray(P_obs, dtype=float).reshape(-1)
    b = np.asarray(P_min, dtype=float).reshape(-1)
    if P.size < 2:
        raise AnalysisError(f"censored fit of P: needs >= 2 runs with a transition, got {P.size}")
    if not (np.all(np.isfinite(P)) and np.all(np.isfinite(b))):
        raise AnalysisError("censored fit of P: non-finite P or bound")
    mu, sd = float(np.mean(P)), float(np.std(P))
    if not sd > 0:
        raise AnalysisError("censored fit of P: the runs with a transition have no spread")
    n = P.size + b.size
    it = 0
    for it in range(1, max_iter + 1):
        lam = _mills((b - mu) / sd)
        e1 = mu + sd * lam
        e2 = mu * mu + sd * sd + sd * lam * (b + mu)
        mu_new = (float(np.sum(P)) + float(np.sum(e1))) / n
        m2 = (float(np.sum(P * P)) + float(np.sum(e2))) / n
        sd_new = math.sqrt(max(m2 - mu_new * mu_new, 1e-30))
        done = abs(mu_new - mu) <= tol * abs(mu) and abs(sd_new - sd) <= tol * sd
        mu, sd = mu_new, sd_new
        if done:
            break
    if not (math.isfinite(mu) and math.isfinite(sd)):
        raise AnalysisError("censored fit of P: did not converge")
    k = math.sqrt(n / (n - 1.0))
    sem = _sem(mu, sd, P, b)
    return CensoredPFit(P_s_cm1_5=mu, P_sem=None if sem is None else sem * k, P_sd=sd * k, n_runs=int(P.size),
                        n_censored=int(b.size), iterations=it, P_sd_ml=sd)
