"""Fixed-h runs far from the lab's own fit: the archive-level self-check.

A run's own checks (`quality`) cannot know what the other runs of its setup
say. Once a setup has enough runs, a run whose prefactor P_i = X_c / (F_in
sqrt(h)) is more than `K_SIGMAS` spreads from the others' (leave-one-out, on
log P: the run-to-run scatter is multiplicative, ~20 % in the paper) is far
from the lab's own law: `compare` leaves it out of the fits and names it, as it
does with suspect runs. The threshold follows the lab's own scatter, so it
moves with the data; with 20 % (Gaussian) scatter and 8 runs a true run is
flagged in 5 of 200 campaigns (tests/analysis/test_lab_outliers.py), while a
transition declared at a quarter of the law is 13 spreads off.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from heaparchive.analysis.fits.runs import FixedRun

__all__ = ["LabOutlier", "lab_outliers", "K_SIGMAS", "MIN_RUNS"]

#: how many spreads of the others' log P make a run an outlier
K_SIGMAS = 6.0
#: below this many runs with a transition in a setup the median and spread are not trusted
MIN_RUNS = 5


@dataclass(frozen=True)
class LabOutlier:
    run_id: str
    P_s_cm1_5: float
    P_others: float  # geometric mean of the other runs' P
    log_sd_others: float
    z: float

    def to_dict(self) -> dict:
        return {"run_id": self.run_id, "P_s_cm1_5": self.P_s_cm1_5, "P_others": self.P_others,
                "log_sd_others": self.log_sd_others, "z": self.z,
                "reason": f"P = {self.P_s_cm1_5:.3g} s/cm^1.5 is {abs(self.z):.1f} spreads of the other runs' "
                          f"log P from their {self.P_others:.3g} (> {K_SIGMAS:g})"}


def lab_outliers(runs: list[FixedRun]) -> list[LabOutlier]:
    """The runs (of one setup) far from the others' prefactor; [] when too few runs."""
    seen = [r for r in runs if not r.censored and r.X_c_cm is not None]
    if len(seen) < MIN_RUNS:
        return []
    P = np.array([r.X_c_cm / (r.F_in_cm2_s * math.sqrt(r.h_cm)) for r in seen])
    logP = np.log(P)
    out = []
    for i, r in enumerate(seen):
        others = np.delete(logP, i)
        sd = float(np.std(others, ddof=1))
        if not sd > 0:
            continue
        z = (float(logP[i]) - float(np.mean(others))) / sd
        if abs(z) > K_SIGMAS:
            out.append(LabOutlier(r.run_id, float(P[i]), float(np.exp(np.mean(others))), sd, z))
    return out
