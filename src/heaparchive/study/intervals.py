"""`heaparchive study intervals`: a Monte Carlo of the paper's model, no video, through
:func:`heaparchive.analysis.compare.compare` on catalog rows.

Each trial is one campaign: ``n_fixed`` fixed-h runs at one flux and one new
variable-h run (h0 = 23.5 cm).  Every run draws its own prefactor P ~ N(3.27,
0.65) (the paper's law) and its own theta_s ~ N(33.5, spread); its X_c follows
the model exactly (fixed: X = P F sqrt(h); variable: the crossing of X = P F
sqrt(h) with h0 - X tan(theta_s)), t_c = X_c^2 tan(theta_s) / (2 F) (a
triangular heap), and the catalog row holds them with measurement noise: X 2 %,
t 3 %, F 1 %, theta 0.5 deg (the variable run's row gives that as its
``theta_s_deg_stderr``).  The fixed runs' h run geometrically from 1.5 cm to where
a run 2 spreads above the law still ends inside the 28 cm cell.  Configurations:

* ``F<flux>-n<n>``: the base case, no run reaches the open end;
* ``...-theta1.5``: theta_s spreads 1.5 deg from run to run and the variable run's
  row has no theta_s (its group's mean and spread stand in);
* ``...-cens``: the fixed runs' h reach up to where n/4 of them on average reach
  the open end (28 cm) before their transition: censored rows (X_c_min 28 cm).

Per configuration: coverage of the 95 % prediction intervals of X_c and t_c
(the measured value inside; an open upper bound covers above), each tail, the
fraction of runs with no t_c interval, the bias of X_c_pred against the law's
crossing at the run's own inputs, and the P in use against the truth: its bias,
its 95 % interval's coverage, P_sd's bias and its chi-square interval's
coverage.  A second part runs :func:`lab_outliers` on campaigns of true runs
(the false-alarm rate) and with one run at twice its law (the catch rate).
Draws are vectorised (numpy, one seeded Generator per configuration).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..analysis.compare import compare
from ..analysis.crossings import crossing_x_P_cm
from ..analysis.fits.runs import FixedRun
from ..analysis.fits.stats import LEVEL, norm_sf, t_quantile
from ..analysis.lab_outliers import lab_outliers
from ..analysis.model import P_PAPER_S_CM1_5 as P0, P_PAPER_SD_S_CM1_5 as SD0

__all__ = ["Config", "CONFIGS", "run_config", "outlier_screen", "run_intervals", "format_intervals"]

H0_CM, THETA_DEG, LENGTH_CM = 23.5, 33.5, 28.0
NOISE = {"X": 0.02, "t": 0.03, "F": 0.01, "theta_deg": 0.5}


@dataclass(frozen=True)
class Config:
    F: float
    n_fixed: int
    theta_spread_deg: float = 0.0
    run_has_theta: bool = True
    censored: bool = False

    @property
    def name(self) -> str:
        tail = ("-theta%g" % self.theta_spread_deg if self.theta_spread_deg else "") + ("-cens" if self.censored else "")
        return f"F{self.F:g}-n{self.n_fixed}{tail}"


CONFIGS = tuple([Config(F, n) for F in (0.75, 2.43) for n in (3, 4, 8)]
                + [Config(F, 4, 1.5, False) for F in (0.75, 2.43)]
                + [Config(F, n, censored=True) for F in (0.75, 2.43) for n in (4, 8)])


def _n_censored(h: np.ndarray, F: float) -> float:
    """Expected number of runs at heights h whose X_c lies beyond the open end."""
    return float(np.sum(norm_sf((LENGTH_CM / (F * np.sqrt(h)) - P0) / SD0)))


def heights(cfg: Config) -> np.ndarray:
    """The fixed runs' h (module docstring); censored configurations: E[censored] = n/4."""
    top = min(20.0, (LENGTH_CM / ((P0 + 2 * SD0) * cfg.F)) ** 2)
    if not cfg.censored:
        return np.geomspace(1.5, max(top, 2.0), cfg.n_fixed)
    lo, hi = 1.6, 400.0
    for _ in range(60):
        mid = math.sqrt(lo * hi)
        lo, hi = (mid, hi) if _n_censored(np.geomspace(1.5, mid, cfg.n_fixed), cfg.F) < cfg.n_fixed / 4 else (lo, mid)
    return np.geomspace(1.5, lo, cfg.n_fixed)


def _draws(cfg: Config, trials: int, rng: np.random.Generator) -> dict:
    """Every trial's true and measured values, vectorised."""
    n, F = cfg.n_fixed, cfg.F
    h = heights(cfg)
    P = rng.normal(P0, SD0, (trials, n + 1))
    P = np.where(P > 0.1, P, 0.1)
    th = THETA_DEG + cfg.theta_spread_deg * rng.standard_normal((trials, n + 1))
    T = np.tan(np.radians(th))
    Xf = P[:, :n] * F * np.sqrt(h)
    Xv = crossing_x_P_cm(P[:, n], F, H0_CM, th[:, n])
    X = np.concatenate([Xf, Xv[:, None]], axis=1)
    t = X * X * T / (2 * F)
    e = rng.standard_normal((4, trials, n + 1))
    return {"h": h, "P": P, "X_true": X, "cens": np.concatenate([(Xf > LENGTH_CM) & cfg.censored, np.zeros((trials, 1), bool)], 1),
            "X": X * (1 + NOISE["X"] * e[0]), "t": t * (1 + NOISE["t"] * e[1]),
            "F": F * (1 + NOISE["F"] * e[2]), "theta": th + NOISE["theta_deg"] * e[3]}


def _rows(d: dict, k: int, cfg: Config) -> list[dict]:
    """Trial k's catalog rows."""
    n, rows = cfg.n_fixed, []
    for j in range(n):
        cens = bool(d["cens"][k, j])
        rows.append({"run_id": f"f{j}", "mode": "fixed", "F_in_cm2_s": float(d["F"][k, j]), "h_cm": float(d["h"][j]),
                     "h0_cm": None, "X_c_cm": None if cens else float(d["X"][k, j]),
                     "t_c_s": None if cens else float(d["t"][k, j]), "theta_s_deg": float(d["theta"][k, j]),
                     "regime": "continuous" if cens else "intermittent", "X_c_min_cm": LENGTH_CM if cens else None})
    rows.append({"run_id": "v", "mode": "variable", "F_in_cm2_s": float(d["F"][k, n]), "h_cm": None, "h0_cm": H0_CM,
                 "X_c_cm": float(d["X"][k, n]), "t_c_s": float(d["t"][k, n]),
                 "theta_s_deg": float(d["theta"][k, n]) if cfg.run_has_theta else None,
                 "theta_s_deg_stderr": NOISE["theta_deg"] if cfg.run_has_theta else None, "regime": "intermittent"})
    return rows


def _side(lo, hi, v) -> tuple[bool, bool]:
    """(below the interval, above it); an open upper bound is never below the value."""
    return v < lo, hi is not None and v > hi


def _trial(d: dict, k: int, cfg: Config) -> dict | None:
    """compare on trial k: what the configuration's figures need, None without a prediction."""
    res = compare(_rows(d, k, cfg), length_cm=None)
    p = next((p for p in res["predictions"] if p["run_id"] == "v"), None)
    if p is None or p["X_c_pred_cm"] is None or not res["groups"]:
        return None
    g, n = res["groups"][0], cfg.n_fixed
    out = {"x": _side(p["X_c_pred_lo_cm"], p["X_c_pred_hi_cm"], d["X"][k, n]) if p["X_c_pred_lo_cm"] is not None
           else None,
           "t": _side(p["t_c_pred_lo_s"], p["t_c_pred_hi_s"], d["t"][k, n]) if p["t_c_pred_lo_s"] is not None else None,
           "x_bias": p["X_c_pred_cm"] / float(crossing_x_P_cm(P0, p["F_in_cm2_s"], H0_CM, p["theta_s_deg"])) - 1,
           "P_bias": p["P_used_s_cm1_5"] / P0 - 1, "censored_P": p["P_source"] == "censored"}
    if p["P_source"] == "censored":
        lo, hi = g["P_censored_lo"], g["P_censored_hi"]
    elif p["P_used_sem"] is not None:
        half = t_quantile(0.5 + LEVEL / 2, g["n_runs"] - 1) * p["P_used_sem"]
        lo, hi = p["P_used_s_cm1_5"] - half, p["P_used_s_cm1_5"] + half
    else:
        lo = hi = None
    out["P_in"] = None if lo is None else bool(lo <= P0 <= hi)
    out["sd"] = None if g["P_sd"] is None or cfg.censored else (g["P_sd"], g["P_sd_unbiased"],
                                                                 g["P_sd_lo"] <= SD0 <= g["P_sd_hi"])
    return out


def _frac(xs) -> float | None:
    xs = [x for x in xs if x is not None]
    return float(np.mean(xs)) if xs else None


def run_config(cfg: Config, trials: int = 1000, seed: int = 0) -> dict:
    """One configuration's figures (module docstring; the CONTRACT's keys first)."""
    rng = np.random.default_rng([seed, int(cfg.F * 100), cfg.n_fixed, int(cfg.theta_spread_deg * 10), cfg.censored])
    d = _draws(cfg, trials, rng)
    got = [r for r in (_trial(d, k, cfg) for k in range(trials)) if r is not None]
    xs = [r["x"] for r in got if r["x"] is not None]
    ts = [r["t"] for r in got if r["t"] is not None]
    sds = [r["sd"] for r in got if r["sd"] is not None]
    return {
        "name": cfg.name, "F_in_cm2_s": cfg.F, "n_fixed": cfg.n_fixed, "trials": trials,
        "X_c_coverage": _frac([not (b or a) for b, a in xs]),
        "t_c_coverage": _frac([not (b or a) for b, a in ts]),
        "t_c_missing_fraction": 1.0 - len(ts) / trials,
        "X_c_bias_rel": _frac([r["x_bias"] for r in got]),
        "X_c_below": _frac([b for b, _ in xs]), "X_c_above": _frac([a for _, a in xs]),
        "t_c_below": _frac([b for b, _ in ts]), "t_c_above": _frac([a for _, a in ts]),
        "X_c_missing_fraction": 1.0 - len(xs) / trials,
        "theta_spread_deg": cfg.theta_spread_deg, "run_has_theta": cfg.run_has_theta,
        "n_censored_mean": float(np.mean(np.sum(d["cens"], axis=1))),
        "censored_P_fraction": _frac([r["censored_P"] for r in got]),
        "P_bias_rel": _frac([r["P_bias"] for r in got]),
        "P_interval_coverage": _frac([r["P_in"] for r in got]),
        "P_sd_bias_rel": _frac([s[0] / SD0 - 1 for s in sds]),
        "P_sd_unbiased_bias_rel": _frac([s[1] / SD0 - 1 for s in sds]),
        "P_sd_interval_coverage": _frac([s[2] for s in sds]),
    }


def outlier_screen(n_runs: int, campaigns: int = 2000, seed: int = 0) -> dict:
    """lab_outliers on campaigns of n_runs true runs (20 % normal scatter on P) and on
    campaigns of n_runs - 1 true runs plus one at twice its law."""
    rng = np.random.default_rng([seed, n_runs, 7])
    F, h = 2.0, 1.0 + np.arange(n_runs)
    X = P0 * F * np.sqrt(h) * (1 + 0.2 * rng.standard_normal((campaigns, n_runs)))
    fp = caught = 0
    for k in range(campaigns):
        runs = [FixedRun(f"f{i}", F, float(h[i]), float(X[k, i])) for i in range(n_runs)]
        fp += bool(lab_outliers(runs))
        runs[-1] = FixedRun("bad", F, float(h[-1]), 2.0 * P0 * F * math.sqrt(h[-1]))
        caught += any(o.run_id == "bad" for o in lab_outliers(runs))
    return {"n_runs": n_runs, "campaigns": campaigns, "false_positive_rate": fp / campaigns,
            "caught_factor_2_rate": caught / campaigns}


def run_intervals(trials: int = 1000, seed: int = 0, configs=CONFIGS, outlier_runs=(6, 8, 16)) -> dict:
    """The study's JSON document: {"configurations": [...], "outlier_screen": [...]}."""
    return {"configurations": [run_config(c, trials, seed) for c in configs],
            "outlier_screen": [outlier_screen(n, 2 * trials, seed) for n in outlier_runs]}


def _pct(v) -> str:
    return "   -" if v is None else f"{100 * v:5.1f}"


def format_intervals(doc: dict) -> str:
    """The study as text: one line per configuration, then the outlier screen."""
    head = ("configuration          trials  X_c cov  below  above   t_c cov  below  above  t miss  X_c bias  "
            "P bias  P cov  P_sd bias  P_sd cov")
    lines = [head, "-" * len(head)]
    for c in doc["configurations"]:
        lines.append(f"{c['name']:<22} {c['trials']:>6}  {_pct(c['X_c_coverage'])}  {_pct(c['X_c_below'])}  "
                     f"{_pct(c['X_c_above'])}   {_pct(c['t_c_coverage'])}  {_pct(c['t_c_below'])}  "
                     f"{_pct(c['t_c_above'])}  {_pct(c['t_c_missing_fraction'])}    {_pct(c['X_c_bias_rel'])}   "
                     f"{_pct(c['P_bias_rel'])}  {_pct(c['P_interval_coverage'])}     {_pct(c['P_sd_bias_rel'])}   "
                     f"{_pct(c['P_sd_interval_coverage'])}")
    lines += ["", "(percent; coverages of 95 % intervals; biases relative)", "",
              "outlier screen (lab_outliers): runs  campaigns  false alarms  caught at 2x"]
    for o in doc["outlier_screen"]:
        lines.append(f"{'':32}{o['n_runs']:>4}  {o['campaigns']:>9}  {_pct(o['false_positive_rate'])} %"
                     f"       {_pct(o['caught_factor_2_rate'])} %")
    return "\n".join(lines) + "\n"
