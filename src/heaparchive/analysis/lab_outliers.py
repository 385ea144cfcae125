"""Fixed-h runs far from the lab's own fit: the archive-level self-check.

A run's own checks (`quality`) cannot know what the other runs of its setup
say, and a suspect run is already left out. A screen on top of that drops true
runs now and then (which biases P up and P_sd down when the dropped runs are
the low ones), so it must pay for itself: it is a test with a stated false-alarm
rate. Once a setup has `MIN_RUNS` runs with a transition, run i's prefactor
P_i = X_c / (F_in sqrt(h)) is set against the others' (leave-one-out, on P
itself: the scatter is normal on P, and on log P the low side has a long tail):

    z_i = (P_i - m) / (m s_rel sqrt(1 + 1/(n-1))),
    s_rel^2 = ((n - 2) s_others^2 / m^2 + PRIOR_DOF PRIOR_REL_SD^2) / (n - 2 + PRIOR_DOF),

m and s_others the others' mean and SD.  The spread pools the others' relative
spread with the paper's (0.65 / 3.27, about 20 %) counted as PRIOR_DOF degrees
of freedom: 4 of the others' own at 6 runs cannot tell a real outlier from a
spread that happens to be small.  A run is flagged when |z_i| exceeds the
Student-t quantile (n - 2 + PRIOR_DOF dof) at 1 - CAMPAIGN_ALPHA / (2 n)
(Bonferroni over the n runs): at most CAMPAIGN_ALPHA of campaigns of true runs
with the paper's scatter lose one.  `heaparchive study intervals` measures the
false-alarm rate on normal 20 % scatter and the rate at which a run at twice its
law is caught (docs/definitions.md).  A run at half its law is only 2.5 spreads
low: no screen at this false-alarm rate can tell it from the scatter.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from heaparchive.analysis.fits.runs import FixedRun
from heaparchive.analysis.fits.stats import t_quantile
from heaparchive.analysis.model import P_PAPER_S_CM1_5, P_PAPER_SD_S_CM1_5

__all__ = ["LabOutlier", "lab_outliers", "threshold", "CAMPAIGN_ALPHA", "PRIOR_DOF", "PRIOR_REL_SD", "MIN_RUNS"]

#: the fraction of campaigns of true runs (normal scatter at the paper's spread) that lose one
CAMPAIGN_ALPHA = 0.01
#: the degrees of freedom the paper's relative spread counts for beside the others' own
PRIOR_DOF = 8
#: the paper's relative run-to-run spread of P
PRIOR_REL_SD = P_PAPER_SD_S_CM1_5 / P_PAPER_S_CM1_5
#: below this many runs with a transition in a setup the mean and spread are not trusted
MIN_RUNS = 5


@dataclass(frozen=True)
class LabOutlier:
    run_id: str
    P_s_cm1_5: float
    P_others: float  # mean of the other runs' P
    rel_sd: float  # the pooled relative spread (module docstring)
    z: float
    threshold: float

    def to_dict(self) -> dict:
        return {"run_id": self.run_id, "P_s_cm1_5": self.P_s_cm1_5, "P_others": self.P_others,
                "rel_sd": self.rel_sd, "z": self.z, "threshold": self.threshold,
                "reason": f"P = {self.P_s_cm1_5:.3g} s/cm^1.5 is {abs(self.z):.1f} spreads from the other runs' "
                          f"{self.P_others:.3g} (> {self.threshold:.2f}: fewer than {CAMPAIGN_ALPHA:.0%} of "
                          "campaigns of true runs have one so far)"}


def threshold(n: int) -> float:
    """|z| above which one of n runs is flagged (module docstring)."""
    return t_quantile(1.0 - CAMPAIGN_ALPHA / (2.0 * n), n - 2 + PRIOR_DOF)


def lab_outliers(runs: list[FixedRun]) -> list[LabOutlier]:
    """The runs (of one setup) far from the others' prefactor; [] when too few runs."""
    seen = [r for r in runs if not r.censored and r.X_c_cm is not None]
    n = len(seen)
    if n < MIN_RUNS:
        return []
    P = np.array([r.X_c_cm / (r.F_in_cm2_s * math.sqrt(r.h_cm)) for r in seen])
    c = threshold(n)
    out = []
    for i, r in enumerate(seen):
        others = np.delete(P, i)
        m = float(np.mean(others))
        rel2 = ((n - 2) * float(np.var(others, ddof=1)) / (m * m) + PRIOR_DOF * PRIOR_REL_SD ** 2) / (n - 2 + PRIOR_DOF)
        z = (float(P[i]) - m) / (m * math.sqrt(rel2 * (1.0 + 1.0 / (n - 1))))
        if abs(z) > c:
            out.append(LabOutlier(r.run_id, float(P[i]), m, math.sqrt(rel2), z, c))
    return out
