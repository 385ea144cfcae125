"""`heaparchive study intervals`: the Monte Carlo of compare's intervals as a command (the CONTRACT's JSON)."""

from __future__ import annotations

import json

from typer.testing import CliRunner

from heaparchive._cli.app import app

runner = CliRunner()
CONTRACT_KEYS = {"name", "F_in_cm2_s", "n_fixed", "trials", "X_c_coverage", "t_c_coverage",
                 "t_c_missing_fraction", "X_c_bias_rel"}


def test_study_intervals_json_has_the_contract_shape():
    res = runner.invoke(app, ["study", "intervals", "--trials", "10", "--json"])
    assert res.exit_code == 0, res.output
    doc = json.loads(res.output)
    names = [c["name"] for c in doc["configurations"]]
    assert {"F0.75-n3", "F2.43-n8", "F2.43-n4-theta1.5", "F0.75-n8-cens"} <= set(names)
    for c in doc["configurations"]:
        assert CONTRACT_KEYS <= set(c) and c["trials"] == 10
        for k in ("X_c_coverage", "t_c_coverage", "t_c_missing_fraction"):
            assert 0.0 <= c[k] <= 1.0
    assert [o["n_runs"] for o in doc["outlier_screen"]] == [6, 8, 16]


def test_study_intervals_refuses_too_few_trials():
    res = runner.invoke(app, ["study", "intervals", "--trials", "3"])
    assert res.exit_code == 2
