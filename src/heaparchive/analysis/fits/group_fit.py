"""All fits of every flux group, and the censored runs checked against them."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Iterable

import numpy as np

from heaparchive._json import finite_or_none
from heaparchive.errors import AnalysisError

from .censored import CensoredPFit, fit_P_censored
from .curves import LinearFit, QuadFit, fit_quadratic, fit_tc_line, tc_consistency
from .groups import FluxGroup, group_runs
from .origin import _check_weighting
from .prefactor import PFit, P_rel_stderrs, fit_P, fit_P_runs
from .runs import FixedRun, run_sort_key

__all__ = ['CensoredCheck', 'GroupFit', 'FitResult', 'check_censored', 'fit_group', 'fit_groups']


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
class GroupFit:
    group: FluxGroup
    P: PFit
    quad: QuadFit
    tc_line: LinearFit | None
    tc_ratio: tuple[float | None, ...]  # per run in group.runs order
    censored_checks: tuple[CensoredCheck, ...]
    theta_s_mean_deg: float | None
    notes: tuple[str, ...] = ()
    tc_per_flux: LinearFit | None = None  # t_c / F_in = b0' + b1' h (times in s^2/cm^2)
    P_censored: CensoredPFit | None = None  # with the censored runs as lower bounds
    theta_s_sd_deg: float | None = None  # run-to-run spread of the runs' theta_s (ddof 1)
    theta_s_n: int = 0  # runs with a theta_s


@dataclass(frozen=True)
class FitResult:
    groups: tuple[GroupFit, ...]
    overall: PFit
    unassigned_censored: tuple[CensoredCheck, ...]
    notes: tuple[str, ...] = field(default=())
    overall_censored: CensoredPFit | None = None

    @property
    def n_censored(self) -> int:
        return sum(len(g.censored_checks) for g in self.groups) + len(self.unassigned_censored)

    @property
    def n_censored_consistent(self) -> int:
        checks = [c for g in self.groups for c in g.censored_checks] + list(self.unassigned_censored)
        return sum(1 for c in checks if c.consistent)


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
              weighting=weighting, P_rel_stderr=P_rel_stderrs(runs))
    quad = fit_quadratic([r.h_cm for r in runs], [r.X_c_cm for r in runs], weighting=weighting)
    if P.P_stderr is None:
        notes.append("one fixed-h run: no stderr for P and a")
    with_t = [r for r in runs if r.t_c_s is not None]
    line = per_flux = None
    try:
        line = fit_tc_line([r.h_cm for r in with_t], [r.t_c_s for r in with_t], weighting=weighting)
        per_flux = fit_tc_line([r.h_cm for r in with_t], [r.t_c_s / r.F_in_cm2_s for r in with_t],
                               weighting=weighting)
        if line.cov is None:
            notes.append("t_c(h) line through exactly 2 runs: no stderr")
    except AnalysisError as exc:
        notes.append(f"no t_c(h) line: {exc}")
    ths = [r.theta_s_deg for r in runs if r.theta_s_deg is not None]
    checks = check_censored(group.censored, P.P_s_cm1_5, P_source="group")
    return GroupFit(group=group, P=P, quad=quad, tc_line=line,
                    tc_ratio=tuple(tc_consistency(runs)), censored_checks=tuple(checks),
                    theta_s_mean_deg=float(np.mean(ths)) if ths else None, notes=tuple(notes),
                    tc_per_flux=per_flux, P_censored=censored_P(runs, group.censored, notes),
                    theta_s_sd_deg=float(np.std(ths, ddof=1)) if len(ths) >= 2 else None, theta_s_n=len(ths))


def censored_P(runs, censored, notes: list[str]) -> CensoredPFit | None:
    """The censored-likelihood P over `runs` (with a transition) and the `censored` bounds;
    None (with a note) when it cannot be fitted."""
    try:
        return fit_P_censored([r.P_s_cm1_5 for r in runs], [r.P_min_s_cm1_5 for r in censored])
    except AnalysisError as exc:
        notes.append(f"no censored-likelihood P: {exc}")
        return None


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
    notes: list[str] = []
    if loose:
        notes.append("censored run(s) with no fixed-h group at their flux, checked against the overall P: "
                     + ", ".join(r.run_id for r in loose))
    pts = sorted((r for r in runs if not r.censored), key=run_sort_key)  # order-independent sums
    cens = sorted((r for r in runs if r.censored), key=run_sort_key)
    oc = censored_P(pts, cens, notes)
    return FitResult(groups=fits, overall=overall, unassigned_censored=loose_checks,
                     notes=tuple(notes), overall_censored=oc)
