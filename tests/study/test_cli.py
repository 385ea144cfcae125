"""`heaparchive study ...`: the three studies as commands (scenes stubbed where they would run)."""

from __future__ import annotations

import json

from typer.testing import CliRunner

from heaparchive._cli.app import app
from heaparchive.study import spotcheck

runner = CliRunner()


def test_study_help_lists_the_studies():
    res = runner.invoke(app, ["study", "--help"])
    assert res.exit_code == 0
    for name in ("stress", "spotcheck", "camera-effects", "trust"):
        assert name in res.output


def test_unknown_camera_effect_is_one_line_and_exit_1(tmp_path):
    out = tmp_path / "out"
    res = runner.invoke(app, ["study", "camera-effects", str(out), "--effects", "blur,fog"])
    assert res.exit_code == 1
    lines = res.output.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: unknown camera effect(s) 'fog' (known: none, ")
    assert not out.exists()  # refused before anything is written


def test_bad_seeds_are_refused(tmp_path):
    res = runner.invoke(app, ["study", "stress", str(tmp_path), "--seeds", "0,x"])
    assert res.exit_code == 1 and "--seeds: expected comma-separated integers" in res.output


def test_spotcheck_command_writes_the_table_and_exits_1_on_a_failed_scene(monkeypatch, tmp_path):
    truth = {"regime": "intermittent", "X_c_cm": 10.0, "t_c_s": 20.0, "theta_s_deg": 33.0, "F_in_cm2_s": 2.0,
             "h_cm": 3.0}

    def fake_run_case(params, workdir, spec="standard"):
        if params["seed"] == 32:
            raise ValueError("no frame could be decoded")
        return {**truth, "X_c_cm": 10.1}, truth

    monkeypatch.setattr(spotcheck, "run_case", fake_run_case)
    monkeypatch.setattr(spotcheck, "SPOT_CHECKS", spotcheck.SPOT_CHECKS[:2])
    res = runner.invoke(app, ["study", "spotcheck", str(tmp_path), "--spec", "quick"])
    assert res.exit_code == 1
    assert "| 60 fps (fixed, F 2, h 3) | 1.00 % | 0.00 |" in res.output and "failed: ValueError" in res.output
    doc = json.loads((tmp_path / "spotcheck.json").read_text())
    assert doc["spec"] == "quick" and [r["seed"] for r in doc["rows"]] == [31, 32]
    assert (tmp_path / "spotcheck.md").read_text().splitlines()[2].startswith("| 60 fps")


def test_stress_command_writes_the_document(monkeypatch, tmp_path):
    from heaparchive.study import stress

    truth = {"regime": "intermittent", "X_c_cm": 10.0, "t_c_s": 20.0, "theta_s_deg": 33.0, "F_in_cm2_s": 2.0}
    calls = []

    def fake_run_case(params, workdir, pts=False):
        calls.append((params, pts))
        return {**truth, "X_c_cm": 10.0 * (1 + params["noise"] / 1000)}, truth

    monkeypatch.setattr(stress, "run_case", fake_run_case)
    res = runner.invoke(app, ["study", "stress", str(tmp_path), "--quick", "--seeds", "3"])
    assert res.exit_code == 0, res.output
    doc = json.loads((tmp_path / "stress.json").read_text())
    assert list(doc) == ["base", "levels", "seeds", "targets", "cpus", "wall_s", "rows", "aggregate", "table"]
    assert doc["seeds"] == [3] and doc["base"] == stress.QUICK_BASE and doc["targets"] == stress.TARGETS
    assert len(doc["rows"]) == sum(len(v) for v in stress.QUICK_LEVELS.values())
    assert len(calls) < len(doc["rows"])  # the base scene (level 0 of each axis) runs once
    assert doc["table"] in res.output and (tmp_path / "stress.txt").read_text() == doc["table"] + "\n"
    assert not (tmp_path / "work").exists()
