"""`heaparchive bench`: the tiny suite end to end, and the pieces it is made of.

No timed assertions: speed numbers belong in docs/benchmarks.md, not in tests.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys

import pytest
from typer.testing import CliRunner

from heaparchive._cli.app import app
from heaparchive.bench import SETTINGS, TINY_SCENES, errors_against_truth
from heaparchive.bench import report, runner, suite
from heaparchive.errors import InputError
from heaparchive.pipeline.spec import load_spec

CONTRACT_KEYS = {"scene", "setting", "frames", "frames_decoded", "wall_s", "decode_only_s", "peak_rss_mb", "err"}
ERR_KEYS = {"X_c_rel", "t_c_s", "theta_s_deg", "F_in_rel"}


def _finite(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    """One run of the tiny suite through the CLI with --json."""
    out = tmp_path_factory.mktemp("bench")
    res = CliRunner().invoke(app, ["bench", "--quick-suite", "--out", str(out), "--json", "--quiet"])
    assert res.exit_code == 0, res.output
    return out, json.loads(res.stdout)


def test_tiny_suite_json_has_the_contract_keys(tiny):
    out, doc = tiny
    assert doc["results"], "no results"
    names = {(r["scene"], r["setting"]) for r in doc["results"]}
    assert names == {(s.name, t) for s in TINY_SCENES for t in ("standard", "quick")}
    for r in doc["results"]:
        assert CONTRACT_KEYS <= set(r), r.keys()
        assert ERR_KEYS <= set(r["err"])
        assert "error" not in r, r["error"]
        assert isinstance(r["frames"], int) and r["frames"] > 0
        # the pipeline's own count (it includes a coarse pass, so it may exceed frames)
        assert isinstance(r["frames_decoded"], int) and r["frames_decoded"] > 0
        for k in ("wall_s", "decode_only_s", "peak_rss_mb", "ratio_to_decode"):
            assert _finite(r[k]) and r[k] > 0, (k, r[k])
        assert r["workers"] == 1
        assert isinstance(r["regime_ok"], bool)
        # the tiny scenes are MJPEG: decode-only is timed with one decoder and with the
        # pipeline's split decoders, and the faster is the baseline of the ratio
        by = r["decode_only_by_decoder"]
        assert _finite(by["single_decoder_s"]) and _finite(by["split_decoders_s"])
        assert r["decode_only_s"] == min(by["single_decoder_s"], by["split_decoders_s"])
        assert r["ratio_to_decode"] == pytest.approx(r["wall_s"] / r["decode_only_s"])
        # the CPU floor: the run's CPU time spread over every CPU of the machine
        assert r["cpu_floor_ratio"] == pytest.approx(r["cpu_s"] / (doc["machine"]["cpus"] * r["decode_only_s"]))
        assert _finite(r["err"]["F_in_rel"])  # the flux applies to every run
        # the fixed cost: the run's own timings of the steps that do not grow with its frames
        t = r["timings"]
        assert r["fixed_s"] == pytest.approx(t["extract_s"] + t["setup_s"] + t["analysis_s"])
        assert 0 < r["fixed_s"] < max(r["wall_s_runs"])
    # the file on disk is the same strict JSON (no NaN)
    on_disk = json.loads((out / "bench.json").read_text(), parse_constant=lambda c: pytest.fail(f"JSON has {c}"))
    assert on_disk["results"] == doc["results"]


def test_errors_are_numbers_where_the_truth_has_a_transition(tiny):
    _, doc = tiny
    truth = {s["name"]: s["truth"] for s in doc["scenes"]}
    assert {t["regime"] for t in truth.values()} == {"intermittent", "continuous"}
    for r in doc["results"]:
        applies = truth[r["scene"]]["regime"] == "intermittent"
        if applies and (r["setting"] == "standard" or r["regime"] == "intermittent"):
            for k in ERR_KEYS:
                assert _finite(r["err"][k]), (r["scene"], r["setting"], k, r["err"])
        if not applies:  # no transition in the truth: no X_c, t_c, theta_s error
            assert r["err"]["X_c_rel"] is None and r["err"]["t_c_s"] is None and r["err"]["theta_s_deg"] is None


def test_tiny_suite_writes_table_and_png(tiny):
    out, doc = tiny
    png = out / "bench.png"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    text = (out / "bench.txt").read_text()
    for s in TINY_SCENES:
        assert s.name in text
    assert "ratio" in text and "Targets" in text
    assert doc["files"]["plot"] == str(png)


def test_table_on_stdout_with_a_subset_reuses_the_cache(tiny):
    out, doc = tiny
    before = sorted(p.name for p in (out / "cache" / "scenes").iterdir())
    res = CliRunner().invoke(app, ["bench", "--quick-suite", "--out", str(out), "--scenes", TINY_SCENES[0].name,
                                   "--settings", "standard", "--quiet"])
    assert res.exit_code == 0, res.output
    lines = res.stdout.splitlines()
    assert any(ln.startswith(TINY_SCENES[0].name) and " standard " in ln for ln in lines)
    assert not any(TINY_SCENES[1].name in ln for ln in lines)
    assert sorted(p.name for p in (out / "cache" / "scenes").iterdir()) == before  # nothing regenerated


def test_unknown_scene_is_one_line_exit_1(tmp_path):
    res = CliRunner().invoke(app, ["bench", "--quick-suite", "--out", str(tmp_path), "--scenes", "nope"])
    assert res.exit_code == 1
    assert "unknown scene 'nope'" in res.output


# ------------------------------------------------------------------- pieces
def test_each_setting_is_standard_with_one_change():
    std = load_spec("standard").to_dict()
    names = [s.name for s in SETTINGS]
    for required in ("standard", "quick", "standard-2w", "standard-no-roi", "standard-no-t0-skip",
                     "standard-no-open-end-stop", "standard+coarse8", "standard-no-spacetime"):
        assert required in names
    for s in SETTINGS:
        spec = suite.build_spec(s)  # validated by parse_spec
        d = spec.to_dict()
        if s.base != "standard":
            continue
        diff = {(sec, k) for sec in ("decode", "measure", "transition", "products")
                for k in set(d[sec]) | set(std[sec]) if d[sec].get(k) != std[sec].get(k)}
        assert diff == {tuple(c.split(".")) for c in s.changes}, (s.name, diff)
        if s.name not in ("standard-no-spacetime", "standard-no-skips"):
            assert len(s.changes) <= 1


def test_full_suite_covers_the_matrix():
    from heaparchive.synth import SceneParams, simulate

    ps = [SceneParams(**s.params) for s in suite.FULL_SCENES]
    assert {p.mode for p in ps} == {"fixed", "variable"}
    assert {p.polarity for p in ps} == {"bright", "dark"}
    assert len({p.codec for p in ps}) >= 2
    assert {(p.width_px, p.height_px) for p in ps} >= {(640, 480), (1024, 768)}
    assert any(p.duration_s and round(p.duration_s * p.fps) == 9000 for p in ps)
    cont = [s for s in suite.FULL_SCENES if s.name.startswith("continuous")]
    assert cont and simulate(**cont[0].params)["summary"]["regime"] == "continuous"
    sc = suite.scaling_scenes()
    assert {(SceneParams(**s.params).width_px, round(SceneParams(**s.params).duration_s * 30)) for s in sc} == \
        {(w, n) for w in (640, 1024) for n in (1000, 3000, 9000)}
    long = [s for s in suite.FULL_SCENES if s.name.startswith("long")][0]
    assert any(suite.scene_key(s) == suite.scene_key(long) for s in sc)  # generated once


def test_scene_key_follows_the_parameters():
    a = suite.Scene("a", dict(F_cm2_s=2.0, seed=1))
    assert suite.scene_key(a) == suite.scene_key(suite.Scene("b", dict(seed=1, F_cm2_s=2.0, h_cm=1.5)))  # defaults
    assert suite.scene_key(a) != suite.scene_key(suite.Scene("a", dict(F_cm2_s=2.0, seed=2)))


def test_select_refuses_unknown_names():
    assert [s.name for s in suite.select(SETTINGS, ["quick", "standard"], "setting")] == ["quick", "standard"]
    with pytest.raises(InputError, match="unknown setting"):
        suite.select(SETTINGS, ["fast"], "setting")


def test_errors_against_truth():
    truth = {"mode": "fixed", "regime": "intermittent", "X_c_cm": 10.0, "t_c_s": 14.0, "theta_s_deg": 33.5,
             "F_in_cm2_s": 2.0, "h_cm": 1.5}
    found = {"regime": "intermittent", "X_c_cm": 10.5, "t_c_s": 13.0, "theta_s_deg": 33.0, "F_in_cm2_s": 1.9,
             "h_cm": 1.6}
    err, ok = errors_against_truth(found, truth)
    assert ok is True
    assert err["X_c_rel"] == pytest.approx(0.05) and err["t_c_s"] == pytest.approx(1.0)
    assert err["theta_s_deg"] == pytest.approx(0.5) and err["F_in_rel"] == pytest.approx(0.05)
    assert err["h_cm"] == pytest.approx(0.1)
    cont = dict(truth, regime="continuous", X_c_cm=None, t_c_s=None, theta_s_deg=None, X_c_min_cm=28.0)
    err, ok = errors_against_truth(dict(found, X_c_min_cm=27.0, regime="continuous"), cont)
    assert ok is True and err["X_c_rel"] is None and err["t_c_s"] is None and err["theta_s_deg"] is None
    assert err["X_c_min_rel"] == pytest.approx(1 / 28)
    err, ok = errors_against_truth(dict(found, regime="continuous", X_c_cm=None, t_c_s=None), truth)
    assert ok is False and err["X_c_rel"] is None
    err, ok = errors_against_truth(dict(found, F_in_cm2_s=float("nan")), truth)
    assert err["F_in_rel"] is None
    assert errors_against_truth(None, truth)[1] is None


def test_pareto_front():
    pts = [(1.0, 0.5, "a"), (2.0, 0.1, "b"), (1.5, 0.6, "c"), (3.0, 0.1, "d"), (4.0, 0.01, "e")]
    assert [p[2] for p in report.pareto_front(pts)] == ["a", "b", "e"]


def test_targets_from_a_document():
    def row(scene, setting, ratio, wall, X=0.01, t=0.1, w=640):
        return {"scene": scene, "setting": setting, "ratio_to_decode": ratio, "wall_s": wall, "width": w,
                "height": 480 if w == 640 else 768, "peak_rss_mb": 300.0, "regime_truth": "intermittent",
                "err": {"X_c_rel": X, "t_c_s": t, "theta_s_deg": 0.1, "F_in_rel": 0.01}}

    doc = {"results": [row("a", "standard", 1.1, 10.0), row("a", "standard-2w", 1.08, 8.0),
                       row("a", "quick", 0.2, 2.0, X=0.06), row("b", "standard", 1.3, 10.0, w=1024),
                       row("b", "quick", 0.2, 2.0, w=1024)],
           "scaling": [{"width": w, "height": h, "frames": n, "wall_s": n * w * h * 1e-8 + 0.5,
                        "peak_rss_mb": 300.0 + n / 1000} for w, h in ((640, 480), (1024, 768))
                       for n in (1000, 3000, 9000)]}
    t = {x["name"]: x for x in report.targets(doc)}
    assert t["standard_1w"]["met"] is False and t["standard_1w"]["value"] == pytest.approx(1.3)
    assert t["standard_2w"]["met"] is False  # 1.08 > 1.05
    assert t["standard_cpu"]["met"] is None and t["batch"]["met"] is None  # not in this document
    doc["results"][0].update(cpu_ratio_to_decode=1.08, fixed_s=0.2)
    doc["batch"] = {"runs": 8, "wall_s": 10.5, "decode_only_sum_s": 10.0, "ratio_to_decode_sum": 1.05}
    t = {x["name"]: x for x in report.targets(doc)}
    assert t["standard_cpu"]["met"] is True and t["batch"]["met"] is True and t["fixed_640"]["met"] is False
    assert t["quick_speedup"]["met"] is True and t["quick_speedup"]["value"] == pytest.approx(5.0)
    assert t["quick_X_c_rel"]["met"] is False and t["quick_t_c_s"]["met"] is True
    assert t["peak_rss_1024"]["met"] is True
    assert t["rss_flat"]["met"] is True and t["linear_frames"]["met"] is True and t["linear_pixels"]["met"] is True
    assert "NOT met" in report.format_text(dict(doc, targets=report.targets(doc)))


def test_cpu_floor():
    assert runner.cpu_floor_ratio(3.0, 1.0, cpus=2) == pytest.approx(1.5)
    assert runner.cpu_floor_ratio(None, 1.0) is None and runner.cpu_floor_ratio(1.0, 0.0) is None
    rows = [{"scene": s, "setting": "standard-2w", "ratio_to_decode": 1.0, "wall_s": 1.0, "cpu_floor_ratio": f}
            for s, f in (("a", 0.6), ("b", 1.1), ("c", 1.2))]
    t = {x["name"]: x for x in report.targets({"results": rows})}
    assert "at most 1.05x on 1 of 3 scenes" in t["standard_2w"]["detail"]
    assert "b: 1.10x" in t["standard_2w"]["detail"]


def test_fixed_cost_floor_and_quick_ceiling():
    def row(scene, setting, wall, fixed, dcpu=1.0):
        return {"scene": scene, "setting": setting, "wall_s": wall, "fixed_s": fixed, "decode_only_cpu_s": dcpu,
                "cpu_ratio_to_decode": 1.3, "ratio_to_decode": 1.3}

    doc = {"results": [row("a", "standard", 1.0, 0.3), row("a", "quick", 0.4, 0.3),
                       row("b", "standard", 4.0, 0.05, dcpu=4.0), row("b", "quick", 0.8, 0.2)]}
    t = {x["name"]: x for x in report.targets(doc)}
    assert "at most 1.1x on 1 of 2 scenes: a: 1.30x, b: 1.01x" in t["standard_cpu"]["detail"]
    assert "at least 4.0x on 1 of 2 scenes: a: 3.33x, b: 20.00x" in t["quick_speedup"]["detail"]


def test_worker_reports_a_failure_as_json(tmp_path):
    job = {"kind": "decode", "archive": str(tmp_path / "none"), "run_id": "x"}
    cp = subprocess.run([sys.executable, "-m", "heaparchive.bench.worker", json.dumps(job)], capture_output=True,
                        text=True, timeout=120)
    assert cp.returncode == 0
    out = json.loads(cp.stdout.strip().splitlines()[-1])
    assert "error" in out and out["kind"] == "decode"
