"""The trust study: its scenes, rows, rates and coverage (stubbed rows), the command's exit code, and two real
tiny scenes: an ordinary one within the targets, a lens without its model that must come out suspect."""

from __future__ import annotations

import json

import pytest

from typer.testing import CliRunner

from heaparchive._cli.app import app
from heaparchive.study import trust
from heaparchive.synth.scene import SceneParams

TRUTH = {"mode": "fixed", "regime": "intermittent", "X_c_cm": 10.0, "t_c_s": 20.0, "theta_s_deg": 33.0,
         "F_in_cm2_s": 2.0, "h_cm": 3.0}


def _found(**changes):
    q = changes.pop("quality", {"status": "ok", "flags": []})
    return {**TRUTH, "X_c_cm_stderr": 0.1, "t_c_s_stderr": 0.2, "theta_s_deg_stderr": 0.1,
            "F_in_cm2_s_stderr": 0.01, "h_cm_stderr": 0.05, "quality": q, **changes}


def test_every_trust_scene_is_a_valid_scene():
    for _, changes, seed in trust.TRUST_SCENES:
        SceneParams(**changes, seed=seed)
    assert len({seed for *_, seed in trust.TRUST_SCENES}) == len(trust.TRUST_SCENES)


def test_rows_rates_and_coverage():
    suspect = {"status": "suspect", "flags": [{"name": "calibration"}]}
    rows = [trust.trust_row("good", {}, 1, _found(X_c_cm=10.05), TRUTH, None),
            trust.trust_row("silent", {}, 2, _found(X_c_cm=11.0), TRUTH, None),          # +10 %, status ok
            trust.trust_row("caught", {}, 3, _found(X_c_cm=11.0, quality=suspect), TRUTH, None),
            trust.trust_row("alarm", {}, 4, _found(quality=suspect), TRUTH, None),
            trust.trust_row("t_c 2 %", {}, 5, _found(t_c_s=20.45), {**TRUTH, "t_c_s": 20.0}, None),
            trust.trust_row("refused", {}, 6, None, None, "AnalysisError: no flux")]
    assert [r["within"] for r in rows] == [True, False, False, True, True, None]
    assert rows[1]["outside"] == {"X_c_rel": rows[1]["errors"]["X_c_rel"]} and rows[2]["flags"] == ["calibration"]
    rates = trust.trust_rates(rows)
    assert rates["silent_failures"] == 1 and rates["silent_scenes"] == ["silent"] and rates["outside"] == 2
    assert rates["false_alarms"] == 1 and rates["within"] == 3 and rates["refused"] == 1
    cov = trust.stderr_coverage(rows)
    assert cov["X_c_cm"] == {"runs": 5, "within_2_stderr": 3, "fraction": 0.6,
                             "median_err_over_stderr": pytest.approx(0.5)}  # of 0, 0, 0.5, 10, 10
    table = trust.format_trust_table(rows, rates, cov)
    assert "| silent | no (X_c_rel) | +10.00 %" in table and "refused: AnalysisError" in table
    assert "Silent failures (outside the targets, status ok): 1 of 2" in table


def test_the_command_exits_1_on_a_silent_failure(monkeypatch, tmp_path):
    def fake_run_case(params, workdir, spec="standard", generator="synth"):
        workdir.mkdir(parents=True)
        return _found(X_c_cm=11.0 if params["seed"] == trust.TRUST_SCENES[1][2] else 10.0), TRUTH

    monkeypatch.setattr(trust, "run_case", fake_run_case)
    monkeypatch.setattr(trust, "SCENE_SETS", {"synth": trust.TRUST_SCENES[:2], "rigsim": trust.RIGSIM_SCENES[:1]})
    res = CliRunner().invoke(app, ["study", "trust", str(tmp_path), "--json", "--generator", "synth"])
    assert res.exit_code == 1, res.output
    doc = json.loads((tmp_path / "trust-synth.json").read_text())
    assert doc["rates"]["silent_failures"] == 1 and len(doc["rows"]) == 2 and doc["generator"] == "synth"
    assert (tmp_path / "trust-synth.md").read_text().startswith("| scene |")
    both = CliRunner().invoke(app, ["study", "trust", str(tmp_path), "--json"])
    assert set(json.loads(both.stdout)) == {"synth", "rigsim"}  # reported apart
    bad = CliRunner().invoke(app, ["study", "trust", str(tmp_path), "--generator", "nope"])
    assert bad.exit_code == 1 and "--generator" in bad.output


def test_every_rigsim_scene_is_distinct_and_spans_the_issue_s_range():
    seeds = [seed for *_, seed in trust.RIGSIM_SCENES]
    assert len(set(seeds)) == len(seeds) and not set(seeds) & {seed for *_, seed in trust.TRUST_SCENES}
    ppc = [c["px_per_cm"] for _, c, _ in trust.RIGSIM_SCENES]
    assert min(ppc) <= 12.5 and max(ppc) >= 40
    assert {c["closed_wall"] for _, c, _ in trust.RIGSIM_SCENES} == {"left", "right"}
    assert {c["polarity"] for _, c, _ in trust.RIGSIM_SCENES} == {"front", "back"}


def test_per_check_rates_count_false_alarms_and_hits():
    suspect = {"status": "suspect", "flags": [{"name": "scale"}]}
    rows = [trust.trust_row("good", {}, 1, _found(X_c_cm=10.05), TRUTH, None),
            trust.trust_row("alarm", {}, 2, _found(quality=suspect), TRUTH, None),
            trust.trust_row("caught", {}, 3, _found(X_c_cm=11.0, quality=suspect), TRUTH, None)]
    assert trust.check_rates(rows) == {"scale": {"false_alarms": 1, "within": 2, "hits": 1, "outside": 1}}


def test_two_tiny_scenes_for_real(tmp_path):
    """480x360, 8 s: an ordinary run within the targets, a barrel lens without its model flagged `calibration`."""
    small = dict(width_px=480, height_px=360, mode="fixed", F_cm2_s=3.0, h_cm=0.5, codec="mjpeg", duration_s=8.0)
    scenes = (("ordinary", small, 301), ("lens k1 -0.1, no model", {**small, "k1": -0.1}, 302))
    rows, rates, table = trust.run_trust(tmp_path, scenes=scenes, log=None)
    ordinary, lens = rows
    assert ordinary["error"] is None and ordinary["within"], ordinary
    assert lens["status"] == "suspect" and "calibration" in lens["flags"], lens
    assert rates["silent_failures"] == 0
    assert set(rates["stderr_coverage"]) == {"X_c_cm", "t_c_s", "theta_s_deg", "F_in_cm2_s", "h_cm"}
    assert "median_err_over_stderr" in rates["stderr_coverage"]["F_in_cm2_s"]
    assert not (tmp_path / "work").exists() or not any((tmp_path / "work").iterdir())


@pytest.mark.slow
def test_a_rigsim_scene_for_real(tmp_path):
    """The second generator through the same study: the stream in view before t0, 21 px/cm, H.264: within the
    (fine) targets, status ok, the wall confirmed by the sand frame."""
    scene = (("rigsim 21 px/cm", dict(codec="h264", px_per_cm=21.0, polarity="front", closed_wall="left",
              stream_offset_cm=0.35, stream_width_px=6, mode="fixed", F_in=2.0, h_cm=3.0, duration_s=22.0), 399),)
    rows, rates, _ = trust.run_trust(tmp_path, scenes=scene, generator="rigsim", log=None)
    [row] = rows
    assert row["error"] is None and row["within"], row
    assert row["status"] == "ok", row
