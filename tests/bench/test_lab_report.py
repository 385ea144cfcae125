"""The bench's per-frame costs and the long-run (issue 27) targets: pure functions of bench.json."""

from __future__ import annotations

import pytest

from heaparchive.bench import lab_report, report
from heaparchive.bench.lab import run_cli
from heaparchive.bench.runner import per_frame_costs


def test_per_frame_costs_against_decode_only():
    row = {"frames": 1000, "frames_decoded": 1000, "cpu_s": 3.0, "fixed_s": 0.5, "decode_only_cpu_s": 2.0,
           "decode_only_s": 1.0}
    c = per_frame_costs(row)
    assert c["decode_cpu_ms_per_frame"] == pytest.approx(2.0)
    assert c["marginal_cpu_ms_per_frame"] == pytest.approx(2.5)
    assert c["marginal_cpu_ratio"] == pytest.approx(1.25)
    assert c["fixed_frames"] == pytest.approx(500.0)  # 0.5 s of fixed cost = 500 frames of decode-only's 1 ms
    assert per_frame_costs({"frames": 10})["marginal_cpu_ratio"] is None


def _lab(ratio_level=1.1, rolled=1.04, speedup=4.5, rss=900.0, batch=1.1):
    runs = [{"scene": "long-3030-1024-mpeg4", "width": 1024, "ratio_to_decode": ratio_level, "quick_speedup": speedup,
             "err_quick": {"X_c_rel": 0.004, "t_c_s": 0.2}, "process_s": 10.0, "repeat": 2},
            {"scene": "long-3030-1024-mpeg4-rolled", "width": 1024, "ratio_to_decode": ratio_level * rolled,
             "rolled_over_level": rolled, "quick_speedup": speedup, "err_quick": {}, "process_s": 10.0 * rolled},
            {"scene": "long-3030-1920-mpeg4", "width": 1920, "ratio_to_decode": ratio_level, "process_peak_rss_mb": rss,
             "quick_speedup": speedup, "err_quick": {}}]
    return {"runs": runs, "batch": {"runs": 9, "wall_s": 11.0, "decode_only_sum_s": 11.0 / batch,
                                    "ratio_to_decode_sum": batch}}


def test_lab_targets_met_and_missed():
    met = {t["name"]: t["met"] for t in report.targets({"lab": _lab()})}
    assert all(met[k] for k in ("lab_ratio", "lab_rolled", "lab_quick", "lab_quick_X_c", "lab_quick_t_c", "lab_rss",
                                "lab_batch"))
    met = {t["name"]: t["met"] for t in report.targets({"lab": _lab(1.3, 1.2, 3.0, 1200.0, 1.5)})}
    assert not any(met[k] for k in ("lab_ratio", "lab_rolled", "lab_quick", "lab_rss", "lab_batch"))
    assert not any(t["name"].startswith("lab") for t in report.targets({}))
    assert "long-3030-1024-mpeg4-rolled" in lab_report.lab_table({"lab": _lab()})


def test_run_cli_measures_a_fresh_process():
    r = run_cli(["--help"])
    assert r["exit_code"] == 0 and r["wall_s"] > 0 and r["cpu_s"] > 0 and r["peak_rss_mb"] > 10
    bad = run_cli(["show", "no-such-run", "--archive", "/nonexistent-archive-wt27"])
    assert bad["exit_code"] == 1 and "error" in bad
