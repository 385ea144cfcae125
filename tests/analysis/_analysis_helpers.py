"""Synthetic catalog rows with known answers, shared by the analysis tests."""

from __future__ import annotations

import json
import math

import numpy as np

from heaparchive.analysis.predict import crossing_x_P_cm

THETA = 33.5
TAN = math.tan(math.radians(THETA))


def fixed_row(run_id, F, h, X=None, t=None, theta=THETA, regime="intermittent", X_min=None):
    return {"run_id": run_id, "mode": "fixed", "F_in_cm2_s": F, "h_cm": h, "h0_cm": None,
            "X_c_cm": X, "t_c_s": t, "theta_s_deg": theta, "regime": regime,
            "X_c_min_cm": X_min}


def variable_row(run_id, F, h0, X=None, t=None, theta=THETA, regime="intermittent", X_min=None):
    return {"run_id": run_id, "mode": "variable", "F_in_cm2_s": F, "h_cm": None, "h0_cm": h0,
            "X_c_cm": X, "t_c_s": t, "theta_s_deg": theta, "regime": regime,
            "X_c_min_cm": X_min}


def campaign(P, fluxes, hs, *, noise=0.02, flux_jitter=0.01, seed=0, h_c_variable=None,
             theta=THETA):
    """Fixed-h runs X_c = P F sqrt(h) (relative Gaussian noise), t_c = X_c^2 tan / (2F);
    for each flux, variable-h runs whose true transition height is in ``h_c_variable``
    (default: the middle of the h range): X_true = P F sqrt(h_c), h0 = h_c + X_true tan.
    Returns (rows, truth) with truth[run_id] = (X_true, t_true, h0)."""
    rng = np.random.default_rng(seed)
    tan = math.tan(math.radians(theta))
    rows, truth = [], {}
    for i, F in enumerate(fluxes):
        for j, h in enumerate(hs):
            Fi = F * (1 + flux_jitter * rng.standard_normal())
            X = P * Fi * math.sqrt(h) * (1 + noise * rng.standard_normal())
            t = X * X * tan / (2 * Fi)
            rows.append(fixed_row(f"fix-{i}-{j}", Fi, h, X, t, theta))
        hcs = h_c_variable if h_c_variable is not None else [0.5 * (min(hs) + max(hs))]
        for k, hc in enumerate(hcs):
            Xt = P * F * math.sqrt(hc)
            h0 = hc + Xt * tan
            assert abs(crossing_x_P_cm(P, F, h0, theta) - Xt) <= 1e-9 * Xt
            tt = Xt * Xt * tan / (2 * F)
            rid = f"var-{i}-{k}"
            rows.append(variable_row(rid, F, h0, Xt, tt, theta))
            truth[rid] = (Xt, tt, h0)
    return rows, truth


def dumps_strict(obj) -> str:
    """JSON dump that fails on NaN/inf."""
    return json.dumps(obj, allow_nan=False, sort_keys=True)


def assert_finite_tree(obj, path="$"):
    """Every float in a nested structure is finite (no NaN/inf anywhere)."""
    if isinstance(obj, dict):
        for k, v in obj.items():
            assert_finite_tree(v, f"{path}.{k}")
    elif isinstance(obj, (list, tuple)):
        for i, v in enumerate(obj):
            assert_finite_tree(v, f"{path}[{i}]")
    elif isinstance(obj, float):
        assert math.isfinite(obj), f"non-finite value at {path}"
