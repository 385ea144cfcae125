"""The archive-level check: a fixed-h run far from its setup's own prefactor is left out of compare and named."""

from __future__ import annotations

import math

import numpy as np

from heaparchive.analysis.compare import compare, format_table
from heaparchive.analysis.fits.runs import FixedRun
from heaparchive.analysis.lab_outliers import lab_outliers


def _row(rid, F, h, X_c):
    return {"run_id": rid, "mode": "fixed", "F_in_cm2_s": F, "h_cm": h, "h0_cm": None, "X_c_cm": X_c,
            "t_c_s": X_c ** 2 * math.tan(math.radians(33.5)) / (2 * F), "theta_s_deg": 33.5,
            "regime": "intermittent", "processed": True}


def _runs(scatter_seed=0, n=8, bad=None):
    rng = np.random.default_rng(scatter_seed)
    rows = []
    for i in range(n):
        F, h = 2.0, 1.0 + i
        X_c = 3.27 * F * math.sqrt(h) * (1 + 0.2 * rng.standard_normal())
        rows.append(_row(f"f{i}", F, h, X_c))
    if bad is not None:
        rows.append(_row("wrong", 2.0, 2.0, bad))
    return rows


def test_a_run_at_a_quarter_of_the_law_is_left_out_and_named():
    rows = _runs(bad=0.25 * 3.27 * 2.0 * math.sqrt(2.0))  # a transition declared far too early
    res = compare(rows, length_cm=None)
    assert [o["run_id"] for o in res["lab_outliers"]] == ["wrong"]
    assert "wrong" not in {r for g in res["groups"] for r in g["fixed_runs"]}
    assert "far from the lab's own fit" in format_table(res)
    clean = compare(_runs(), length_cm=None)
    assert clean["lab_outliers"] == []
    assert abs(res["overall"]["P_s_cm1_5"] - clean["overall"]["P_s_cm1_5"]) < 1e-9


def test_false_alarms_at_most_1_percent_at_6_runs_and_a_run_at_twice_its_law_caught():
    """Normal 20 % scatter on P, 6 runs: a campaign of true runs loses one in <= 1 % (the screen's
    stated rate); a run at 2x its law beside 5 true ones is flagged in most campaigns."""
    fp = caught = 0
    m = 600
    for seed in range(m):
        runs = [FixedRun(r["run_id"], r["F_in_cm2_s"], r["h_cm"], r["X_c_cm"]) for r in _runs(seed, n=6)]
        fp += bool(lab_outliers(runs))
        runs[-1] = FixedRun("bad", 2.0, 6.0, 2 * 3.27 * 2.0 * math.sqrt(6.0))
        caught += [o.run_id for o in lab_outliers(runs)] == ["bad"]
    assert fp / m <= 0.01  # measured: 1 of 600 (study intervals: 0.15 % of 2000 campaigns)
    assert caught / m >= 0.65  # measured: 0.76 of 2000 campaigns (study intervals)


def test_few_runs_are_not_judged():
    few = [FixedRun(r["run_id"], r["F_in_cm2_s"], r["h_cm"], r["X_c_cm"]) for r in _runs(0, n=3, bad=1.0)]
    assert lab_outliers(few) == []
