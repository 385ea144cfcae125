"""compare detects a variable-h run that breaks the fixed-h law, and passes
one that keeps it: synth -> ingest -> process -> compare, on small short runs
(the generator's `law_break_frac` sets the break; the truth gives both X_c).

The tolerance is the tool's own accuracy: a prediction combines fixed-h
measurements and is compared with one more measurement, each held to
accuracy.TARGETS["X_c_rel"], so agreement means within three targets (or three
times the fixed-h runs' own scatter of P, if larger); a break is detected when
the disagreement is more than twice that tolerance."""

from __future__ import annotations

import json
import math

import pytest
from typer.testing import CliRunner

from heaparchive._cli.app import app
from heaparchive.study.accuracy import TARGETS
from heaparchive.synth import generate, simulate

pytestmark = pytest.mark.slow

runner = CliRunner()
F = 1.0
#: a short cell at 320 px is ~20 px/cm; one flux; transitions within 4-23 s
COMMON = dict(width_px=320, height_px=240, fps=20.0, codec="mjpeg", length_cm=14.0, F_cm2_s=F)
FIXED = {"f1": dict(h_cm=1.0, seed=1), "f2": dict(h_cm=2.0, seed=2), "f4": dict(h_cm=4.0, seed=3)}
VARIABLE = {"v-keeps": dict(h0_cm=8.0, seed=4, law_break_frac=0.0),
            "v-breaks": dict(h0_cm=8.0, seed=5, law_break_frac=0.3)}
#: the video ends this long after the truth's transition
TAIL_S = 5.0


def _cli(*args) -> str:
    res = runner.invoke(app, [str(a) for a in args])
    assert res.exit_code == 0, res.output
    return res.stdout


def _generate(folder, stem: str, **p) -> dict:
    """One run, its video cut TAIL_S after the transition; returns the truth summary."""
    probe = simulate(**{**COMMON, "fps": 5.0}, **p, duration_s=2.0)["model"]
    duration = 1.0 + probe["t_c_model_s"] + TAIL_S
    return generate(folder, stem=stem, **COMMON, **p, duration_s=duration, run_id=stem).summary


@pytest.fixture(scope="module")
def compared(tmp_path_factory):
    d = tmp_path_factory.mktemp("detect")
    truth = {stem: _generate(d / "scenes", stem, mode="fixed", **p) for stem, p in FIXED.items()}
    truth |= {stem: _generate(d / "scenes", stem, mode="variable", **p) for stem, p in VARIABLE.items()}
    arch = d / "arch"
    _cli("ingest", d / "scenes", "--archive", arch, "--json")
    rep = json.loads(_cli("process", "--all", "--archive", arch, "--json"))
    assert rep["failed"] == []
    rows = json.loads(_cli("runs", "--json", "--archive", arch))
    out = json.loads(_cli("compare", "--json", "--include-suspect", "--archive", arch))
    return truth, rows, out


def _tolerance(rows: list[dict]) -> float:
    fixed = [r for r in rows if r["mode"] == "fixed" and r["X_c_cm"] is not None]
    assert len(fixed) == 3
    P = [r["X_c_cm"] / (r["F_in_cm2_s"] * math.sqrt(r["h_cm"])) for r in fixed]
    mean = sum(P) / len(P)
    scatter = math.sqrt(sum((p - mean) ** 2 for p in P) / (len(P) - 1)) / mean
    return max(3 * TARGETS["X_c_rel"], 3 * scatter)


def _prediction(out: dict, run_id: str) -> dict:
    return next(p for p in out["predictions"] if p["run_id"] == run_id)


def test_the_truth_breaks_the_law_as_set(compared):
    truth, _, _ = compared
    for stem, p in VARIABLE.items():
        sm = truth[stem]
        assert sm["regime"] == "intermittent"
        assert sm["X_c_cm"] == pytest.approx((1 + p["law_break_frac"]) * sm["X_c_law_cm"], rel=1e-5)


def test_compare_passes_the_run_that_keeps_the_law(compared):
    _, rows, out = compared
    pred = _prediction(out, "v-keeps")
    assert pred["X_c_pred_cm"] is not None and pred["X_c_meas_cm"] is not None
    rel = pred["X_c_meas_cm"] / pred["X_c_pred_cm"] - 1
    assert abs(rel) < _tolerance(rows), (rel, pred)


def test_compare_detects_the_run_that_breaks_the_law(compared):
    truth, rows, out = compared
    pred = _prediction(out, "v-breaks")
    tol = _tolerance(rows)
    rel = pred["X_c_meas_cm"] / pred["X_c_pred_cm"] - 1
    assert rel > 2 * tol, (rel, tol, pred)
    # and by about the amount set: measured against the law's crossing
    assert rel == pytest.approx(VARIABLE["v-breaks"]["law_break_frac"], abs=tol)
    assert pred["X_c_meas_cm"] == pytest.approx(truth["v-breaks"]["X_c_cm"], rel=TARGETS["X_c_rel"])
