"""`heaparchive study intervals`: compare's intervals and P estimates hold their targets in the Monte Carlo
of the paper's model (issue 29). 1000 trials per configuration resolve +-1.5 points of a 95 % coverage
(binomial sd 0.7 points); the draws are seeded, so the figures are those of docs/definitions.md."""

import pytest

from heaparchive.study.intervals import CONFIGS, Config, outlier_screen, run_config

BASE = [c for c in CONFIGS if not c.censored and not c.theta_spread_deg]


def test_a_small_run_has_the_contract_keys():
    r = run_config(Config(0.75, 3), trials=20)
    assert {"name", "F_in_cm2_s", "n_fixed", "trials", "X_c_coverage", "t_c_coverage", "t_c_missing_fraction",
            "X_c_bias_rel"} <= set(r)
    assert r["name"] == "F0.75-n3" and r["trials"] == 20 and r["t_c_missing_fraction"] == 0.0
    assert 0.0 <= r["X_c_coverage"] <= 1.0


@pytest.mark.slow
@pytest.mark.parametrize("cfg", BASE, ids=lambda c: c.name)
def test_t_c_and_X_c_intervals_hold_at_n_3_4_8_and_both_fluxes(cfg):
    r = run_config(cfg, trials=1000)
    assert r["t_c_missing_fraction"] == 0.0
    assert 0.935 <= r["t_c_coverage"] <= 0.965
    assert 0.015 <= r["t_c_below"] <= 0.035 and 0.015 <= r["t_c_above"] <= 0.035
    assert 0.935 <= r["X_c_coverage"] <= 0.965


@pytest.mark.slow
@pytest.mark.parametrize("cfg", [c for c in CONFIGS if c.theta_spread_deg], ids=lambda c: c.name)
def test_X_c_interval_holds_with_a_1_5_degree_theta_spread(cfg):
    r = run_config(cfg, trials=1000)
    assert 0.935 <= r["X_c_coverage"] <= 0.965


@pytest.mark.slow
@pytest.mark.parametrize("F", [0.75, 2.43])
def test_censored_P_in_use_unbiased_and_its_interval_covers(F):
    eight = run_config(Config(F, 8, censored=True), trials=1000)
    assert 1.5 <= eight["n_censored_mean"] <= 2.5 and eight["censored_P_fraction"] > 0.95
    assert abs(eight["X_c_bias_rel"]) <= 0.005
    four = run_config(Config(F, 4, censored=True), trials=1000)
    assert abs(four["P_interval_coverage"] - 0.95) <= 0.02


@pytest.mark.slow
def test_outlier_screen_rates():
    o = outlier_screen(6, campaigns=2000)
    assert o["false_positive_rate"] <= 0.01 and o["caught_factor_2_rate"] >= 0.65
