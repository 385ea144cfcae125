"""The spot-check runner: rows, errors, failures and the table (run_case stubbed;
the real scenes are run by `heaparchive study spotcheck`, docs/stress.md)."""

from heaparchive.study import spotcheck
from heaparchive.synth.scene import SceneParams


def test_every_spot_check_is_a_valid_scene():
    for label, changes, seed in spotcheck.SPOT_CHECKS:
        SceneParams(**changes, seed=seed)  # raises on a bad field or value


def test_rows_table_and_a_failed_scene(monkeypatch, tmp_path):
    truth = {"regime": "intermittent", "X_c_cm": 10.0, "t_c_s": 20.0, "theta_s_deg": 33.0, "F_in_cm2_s": 2.0,
             "h_cm": 3.0}
    calls = []

    def fake_run_case(params, workdir, spec="standard"):
        calls.append((params["seed"], spec))
        workdir.mkdir(parents=True)
        (workdir / "scene.mp4").write_bytes(b"x")  # what a real case leaves
        if params["seed"] == 32:
            raise ValueError("no frame could be decoded")
        return {**truth, "X_c_cm": 10.1, "t_c_s": 19.9, "h_cm": 3.02}, truth

    monkeypatch.setattr(spotcheck, "run_case", fake_run_case)
    monkeypatch.setattr(spotcheck, "SPOT_CHECKS", spotcheck.SPOT_CHECKS[:2])
    rows = spotcheck.spot_checks(tmp_path, spec="quick")
    assert calls == [(31, "quick"), (32, "quick")]
    ok, bad = rows
    assert abs(ok["X_c_rel_err"] - 0.01) < 1e-12 and abs(ok["t_c_err_s"] + 0.1) < 1e-12 and ok["regime_ok"]
    assert abs(ok["h_err_cm"] - 0.02) < 1e-12 and ok["error"] is None
    assert bad["error"] == "ValueError: no frame could be decoded" and bad["regime_ok"] is False
    table = spotcheck.format_spot_table(rows).splitlines()
    assert table[2] == "| 60 fps (fixed, F 2, h 3) | 1.00 % | 0.10 | 0.00 | 0.00 % | 0.02 | right |"
    assert "failed: ValueError" in table[3]
    assert not any(tmp_path.iterdir())  # each scene's folder is removed
