"""Flux groups of fixed-h runs.

Sort the fluxes ascending; the smallest opens a group; each next flux joins
the current group while ``F <= F_first * (1 + flux_tol)`` (F_first the
smallest member of that group), otherwise it opens a new group.  Every group
therefore spans a ratio ``max/min <= 1 + flux_tol``; the result depends only
on the multiset of fluxes (not on input order) and is invariant to a change of
units.  Only fixed-h runs with a transition form groups; censored runs (no
transition: ``X_c_min`` lower bounds) are attached afterwards to the group
whose mean flux is nearest in ratio, if within ``1 + flux_tol``, so they
cannot change any point estimate.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Iterable, Sequence

import numpy as np

from heaparchive.errors import InputError

from .origin import _as_data
from .runs import FixedRun, run_sort_key

__all__ = ['FluxGroup', 'group_by_flux', 'match_group', 'group_runs']


@dataclass(frozen=True)
class FluxGroup:
    """Fixed-h runs with a transition whose fluxes lie within flux_tol, plus the
    censored runs attached to it."""

    F_in_cm2_s: float  # mean flux of the members with a transition
    F_min_cm2_s: float
    F_max_cm2_s: float
    runs: tuple[FixedRun, ...]
    censored: tuple[FixedRun, ...] = ()


def check_flux_tol(flux_tol: float) -> float:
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
    tol = check_flux_tol(flux_tol)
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
    tol = check_flux_tol(flux_tol)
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
    pts = sorted((r for r in runs if not r.censored), key=run_sort_key)
    cens = sorted((r for r in runs if r.censored), key=run_sort_key)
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
