"""The generator's run-to-run variability (issue 15, section 6): stochastic
sawtooth amplitudes, partial avalanches, slope fluctuations before the onset,
a mass loss that moves tc_ratio, and variable-h runs that break the fixed-h
law by a set amount. Each is measured from the truth series and from rendered
frames; with everything off the scenes are byte-identical to before."""

from __future__ import annotations

import hashlib
import json
import math

import numpy as np
import pytest
from typer.testing import CliRunner

from _synth_helpers import SMALL, TINY
from heaparchive._cli.app import app
from heaparchive.definitions import mean_slope_deg
from heaparchive.errors import InputError
from heaparchive.synth import Layout, SceneParams, iter_frames, simulate

#: sha256 of every frame and of the truth series, taken before the variability existed
_PINNED = {
    "fixed": (dict(SMALL),
              "a6c95ecba370c5bd0cafb8fc6d8fbced77002f5343a7e8fbd9f63b29c98c1301",
              "b1f5d61c5c1058da570b08db6144f47ffafefdbc65641b6e22a6d84e24d8c500"),
    "variable": (dict(width_px=320, height_px=240, fps=15.0, mode="variable", h0_cm=6.0,
                      length_cm=14.0, duration_s=14.0, seed=4),
                 "70ce5914cbbea2c0546b511f67127a6272ae0e54b85126571e74f2cb0863e4b1",
                 "d5eb2d85f37ab2a031a848448a29693acb916ad7b95ce5c8ecd47cbff698774a"),
}
#: a clean picture (no noise, texture, jet or container) for measuring frames
CLEAN = dict(width_px=320, height_px=240, fps=15.0, h_cm=0.5, seed=3, noise=0.0, texture=0.0,
             light_gradient=0.0, show_jet=False, show_container=False)
#: many cycles, truth only (the schedule runs to the open end whatever the video length)
LONG = dict(fps=5.0, duration_s=2.0, length_cm=100.0, h_cm=0.2, motor_step_cm=0.1)
F = 2.68


def _series(doc):
    return {k: np.array([np.nan if v is None else v for v in vals], dtype=float)
            for k, vals in doc["series"].items()}


def _image_profile(img: np.ndarray, lay: Layout) -> tuple[np.ndarray, np.ndarray]:
    """(x_cm, height_cm) of each cell column from a clean bright frame: the
    sand coverage (0 = back plate, 1 = sand) summed over the rows above the floor."""
    g = img.astype(float)
    cols = np.arange(lay.wall_col_left, lay.cell_end_col)
    above = g[: lay.floor_row_px, cols]
    bg = np.median(g[2:8, cols])
    sand = np.median(g[lay.floor_row_px - 3, lay.wall_col_left + 1:lay.wall_col_left + 4])
    cover = np.clip((above - bg) / (sand - bg), 0.0, 1.0)
    return (cols + 0.5 - lay.wall_col_left) / lay.px_per_cm, cover.sum(axis=0) / lay.px_per_cm


def _image_measure(img: np.ndarray, lay: Layout) -> tuple[float, float, float]:
    """(X, theta, area) measured from one clean frame."""
    x, H = _image_profile(img, lay)
    wet = np.flatnonzero(H > 0.5 / lay.px_per_cm)
    X = float(x[wet[-1]]) if wet.size else 0.0
    dx = 1.0 / lay.px_per_cm
    return X, mean_slope_deg(x, H, X), float(H.sum() * dx)


def _frames_at(kw: dict, times_video: list[float]) -> dict[float, np.ndarray]:
    """The frames nearest the given video times (one pass over the scene)."""
    want = {round(t * kw["fps"]) for t in times_video}
    return {i / kw["fps"]: img for i, (_, img) in enumerate(iter_frames(**kw)) if i in want}


def _quiet_frames(av: list[dict], t: np.ndarray) -> list[tuple[dict, int, int]]:
    """(avalanche, last frame before it, first frame after it), where both
    frames fall in the plateaus next to it (short plateaus can have none)."""
    out = []
    for prev, a, nxt in zip(av[:-2], av[1:-1], av[2:]):
        i0 = int(np.searchsorted(t, a["t_start"])) - 1
        i1 = int(np.searchsorted(t, a["t_end"], side="right"))
        if i1 < t.size and t[i0] > prev["t_end"] and t[i1] < nxt["t_start"]:
            out.append((a, i0, i1))
    return out


# ------------------------------------------------------------------ off = unchanged
@pytest.mark.parametrize("case", sorted(_PINNED))
def test_off_leaves_frames_and_truth_series_byte_identical(case):
    kw, frames_sha, series_sha = _PINNED[case]
    off = dict(sawtooth_cv=0.0, partial_avalanche_frac=0.0, pre_onset_slope_noise_deg=0.0,
               mass_loss_frac=0.0, law_break_frac=0.0)
    h = hashlib.sha256()
    for _, img in iter_frames(**kw, **off):
        h.update(img.tobytes())
    assert h.hexdigest() == frames_sha
    series = simulate(**kw)["series"]
    assert hashlib.sha256(json.dumps(series, sort_keys=True).encode()).hexdigest() == series_sha


def test_off_keeps_the_run_id_and_any_feature_changes_it():
    p = SceneParams()
    assert p.derived_run_id == "synth-fixed-F2.68-h1.5-s0"
    for k in ("sawtooth_cv", "partial_avalanche_frac", "pre_onset_slope_noise_deg", "mass_loss_frac"):
        assert p.replace(**{k: 0.2}).derived_run_id != p.derived_run_id


# ------------------------------------------------------------------ 1. sawtooth amplitudes
def _drop_spread(cv: float, seed: int) -> tuple[float, float]:
    """Mean and relative spread of the slope drop of the avalanches, measured
    on the truth profile at each avalanche's start and end."""
    av = simulate(**LONG, seed=seed, sawtooth_cv=cv)["events"]["avalanches"]
    drop = np.array([a["theta_before_deg"] - a["theta_after_deg"] for a in av])
    assert drop.size > 50
    return float(drop.mean()), float(drop.std() / drop.mean())


@pytest.mark.parametrize("cv", [0.15, 0.3])
def test_sawtooth_cv_spreads_each_cycles_amplitude(cv):
    for seed in (1, 2):
        m0, base = _drop_spread(0.0, seed)  # the jitter alone (~0.15)
        m1, spread = _drop_spread(cv, seed)
        assert base < 0.2
        excess = math.sqrt(max(spread**2 - base**2, 0.0))
        assert excess == pytest.approx(cv, abs=0.07), (seed, spread, base)
        assert m1 == pytest.approx(m0, rel=0.15)  # the mean amplitude stays


def test_sawtooth_cv_shows_in_the_truth_series():
    """The slope drops seen in the theta series (frames just before and just
    after each avalanche) spread as set."""
    def series_drops(cv):
        doc = simulate(fps=10.0, duration_s=300.0, length_cm=40.0, h_cm=0.3, motor_step_cm=0.1,
                       seed=1, sawtooth_cv=cv)
        s = _series(doc)
        d = np.array([s["theta"][i0] - s["theta"][i1]
                      for _, i0, i1 in _quiet_frames(doc["events"]["avalanches"], s["t"])])
        assert d.size > 30
        return d.std() / d.mean()
    base, spread = series_drops(0.0), series_drops(0.3)
    assert base < 0.2
    assert math.sqrt(max(spread**2 - base**2, 0.0)) == pytest.approx(0.3, abs=0.08)


# ------------------------------------------------------------------ 2. partial avalanches
def test_partial_avalanches_leave_X_in_place_and_are_flagged():
    doc = simulate(**LONG, seed=1, partial_avalanche_frac=0.3)
    av = doc["events"]["avalanches"]
    part = np.array([a["partial"] for a in av])
    assert part.mean() == pytest.approx(0.3, abs=0.1)
    assert not np.any(part[1:] & part[:-1])  # never two in a row
    for a in av:
        drop = a["theta_before_deg"] - a["theta_after_deg"]
        if a["partial"]:
            assert a["dX_cm"] == 0 and a["X_after"] == a["X_before"]
            assert 0.2 < drop < 1.8  # the truth profile shows a smaller drop
        else:
            assert a["dX_cm"] > 0.05
            assert drop > 0.8


def test_partial_cycles_have_no_X_step_in_the_series_or_the_frames():
    kw = dict(CLEAN, fps=30.0, duration_s=14.0, partial_avalanche_frac=0.5)
    doc = simulate(**kw)
    s = _series(doc)
    quiet = _quiet_frames(doc["events"]["avalanches"], s["t"])
    assert sum(a["partial"] for a, _, _ in quiet) >= 3 and sum(not a["partial"] for a, _, _ in quiet) >= 3
    seen = [a for a in doc["events"]["avalanches"] if a["t_start"] <= s["t"][-1]]
    assert doc["summary"]["n_avalanches"] == len(seen)
    assert doc["summary"]["n_partial_avalanches"] == sum(a["partial"] for a in seen) >= 3
    for a, i0, i1 in quiet:  # the truth series
        dX = s["X"][i1] - s["X"][i0]
        assert dX == 0 if a["partial"] else dX > 0.3
        assert s["theta"][i1] < s["theta"][i0] - 0.2  # both relieve the slope
    frames = dict(enumerate(img for _, img in iter_frames(**kw)))
    lay = Layout.for_params(SceneParams(**kw))
    for a, i0, i1 in quiet:  # the rendered frames: the toe stays for a partial one
        (X0, th0, _), (X1, th1, _) = _image_measure(frames[i0], lay), _image_measure(frames[i1], lay)
        if a["partial"]:
            assert abs(X1 - X0) <= 1.01 / lay.px_per_cm
        else:
            assert X1 - X0 >= 3 / lay.px_per_cm
        assert th1 < th0 - 0.2


def test_partial_avalanches_keep_mass():
    doc = simulate(fps=10.0, duration_s=120.0, h_cm=0.5, seed=1, partial_avalanche_frac=0.4)
    s, sm = _series(doc), doc["summary"]
    grow = (s["t"] > 0.05) & (s["t"] <= (sm["t_open_s"] or s["t"][-1]))
    assert np.allclose(s["area"][grow], sm["F_in_cm2_s"] * s["t"][grow], rtol=1e-3)


# ------------------------------------------------------------------ 3. pre-onset fluctuations
def test_pre_onset_slope_noise_moves_theta_not_X():
    base = dict(fps=15.0, duration_s=30.0, seed=1)
    off, on = simulate(**base), simulate(**base, pre_onset_slope_noise_deg=0.4)
    s0, s1 = _series(off), _series(on)
    t_c = off["summary"]["t_c_s"]
    sel = (s0["t"] > 0.6) & (s0["t"] < t_c - 0.6)
    d = s1["theta"][sel] - s0["theta"][sel]
    assert np.std(d) == pytest.approx(0.4, rel=0.1)
    assert abs(np.mean(d)) < 0.1
    assert np.array_equal(s1["X"], s0["X"])  # X keeps growing as before: no stall
    assert np.all(np.diff(s1["X"][s1["t"] <= t_c]) >= 0)
    assert on["summary"]["X_c_cm"] == off["summary"]["X_c_cm"]
    assert on["summary"]["t_c_s"] == off["summary"]["t_c_s"]
    grow = s1["t"] > 0.05
    assert np.allclose(s1["area"][grow], F * s1["t"][grow], rtol=1e-3)
    after = s0["t"] > t_c + 0.1  # the intermittent regime is untouched
    assert np.array_equal(s1["theta"][after], s0["theta"][after])


def test_pre_onset_slope_noise_shows_in_the_frames():
    kw = dict(CLEAN, duration_s=5.5)
    times = list(np.arange(2.5, 5.3, 2 / 15))
    f0 = _frames_at(kw, times)
    f1 = _frames_at({**kw, "pre_onset_slope_noise_deg": 0.5}, times)
    lay = Layout.for_params(SceneParams(**kw))
    d = [_image_measure(f1[t], lay)[1] - _image_measure(f0[t], lay)[1] for t in sorted(f0)]
    dX = [_image_measure(f1[t], lay)[0] - _image_measure(f0[t], lay)[0] for t in sorted(f0)]
    assert len(d) >= 15
    assert np.std(d) == pytest.approx(0.5, rel=0.35)
    assert np.max(np.abs(dX)) <= 1.01 / lay.px_per_cm


# ------------------------------------------------------------------ 4. mass loss
def test_mass_loss_lowers_the_visible_flux_and_sets_tc_ratio():
    base = dict(fps=15.0, duration_s=40.0, seed=1)
    off, on = simulate(**base), simulate(**base, mass_loss_frac=0.3)
    s, sm = _series(on), on["summary"]
    cont = (s["t"] > 0.5) & (s["t"] < sm["t_c_s"])
    slope = np.polyfit(s["t"][cont], s["area"][cont], 1)[0]
    assert slope == pytest.approx(0.7 * F, rel=1e-3)
    assert sm["F_in_cm2_s"] == pytest.approx(0.7 * F) and sm["F_pour_cm2_s"] == F
    grow = s["t"] > 0.05
    assert np.allclose(s["area"][grow], 0.7 * F * s["t"][grow], rtol=1e-3)  # the visible heap conserves mass
    # tc_ratio from the truth's own answers, against the visible and the poured flux
    tri = sm["X_c_cm"] ** 2 * math.tan(math.radians(sm["theta_s_deg"])) / 2.0
    assert sm["tc_ratio"] == pytest.approx(sm["t_c_s"] * sm["F_in_cm2_s"] / tri, rel=1e-5)
    assert sm["tc_ratio_pour"] == pytest.approx(sm["t_c_s"] * F / tri, rel=1e-5)
    assert sm["tc_ratio_pour"] == pytest.approx(sm["tc_ratio"] / 0.7, rel=1e-5)
    assert sm["tc_ratio"] == pytest.approx(off["summary"]["tc_ratio"], abs=0.01)  # ~1: mass conservation
    assert off["summary"]["tc_ratio_pour"] == off["summary"]["tc_ratio"]
    # the transition law sees the visible flux: X_c = P F_visible sqrt(h)
    assert sm["X_c_cm"] == pytest.approx(3.27 * 0.7 * F * math.sqrt(1.5), rel=1e-6)


def test_mass_loss_shows_in_the_frames():
    kw = dict(CLEAN, duration_s=4.5, mass_loss_frac=0.25)
    times = list(np.arange(1.6, 4.4, 0.2))
    frames = _frames_at(kw, times)
    lay = Layout.for_params(SceneParams(**kw))
    t = np.array(sorted(frames)) - 1.0
    area = np.array([_image_measure(frames[k], lay)[2] for k in sorted(frames)])
    assert np.polyfit(t, area, 1)[0] == pytest.approx(0.75 * F, rel=0.03)


# ------------------------------------------------------------------ 5. law break
def _first_stall(s) -> tuple[float, float]:
    """(X, t) where the truth series' X first stops growing."""
    i = int(np.flatnonzero((np.diff(s["X"]) == 0) & (s["t"][1:] > 0.1))[0])
    return float(s["X"][i]), float(s["t"][i])


@pytest.mark.parametrize("frac", [0.0, 0.3, -0.2])
def test_law_break_moves_the_variable_transition_by_the_set_factor(frac):
    P, Fv, h0, th = 3.27, 1.5, 8.0, 33.5
    doc = simulate(mode="variable", F_cm2_s=Fv, h0_cm=h0, fps=30.0, duration_s=30.0, seed=2,
                   law_break_frac=frac)
    sm = doc["summary"]
    # the fixed-h law's crossing, solved here: X = P F sqrt(h0 - X tan(theta_s))
    k2, tn = (P * Fv) ** 2, math.tan(math.radians(th))
    X_law = (-k2 * tn + math.sqrt((k2 * tn) ** 2 + 4 * k2 * h0)) / 2
    assert sm["X_c_law_cm"] == pytest.approx(X_law, rel=1e-6)
    assert sm["X_c_cm"] == pytest.approx((1 + frac) * X_law, rel=1e-5)
    X_stall, t_stall = _first_stall(_series(doc))
    assert X_stall == pytest.approx((1 + frac) * X_law, abs=0.02)
    assert t_stall == pytest.approx(sm["t_c_s"], abs=1.5 / 30)


# ------------------------------------------------------------------ validation and CLI
@pytest.mark.parametrize("key,bad", [
    ("sawtooth_cv", -0.1), ("sawtooth_cv", 1.5), ("sawtooth_cv", "x"),
    ("partial_avalanche_frac", 0.6), ("partial_avalanche_frac", -0.01),
    ("pre_onset_slope_noise_deg", 3.0), ("pre_onset_slope_noise_deg", float("nan")),
    ("mass_loss_frac", 0.95), ("mass_loss_frac", True),
    ("law_break_frac", 1.5), ("law_break_frac", -0.6),
])
def test_bad_values_are_refused_naming_the_key(key, bad):
    with pytest.raises(InputError, match=rf"SceneParams\.{key}: expected"):
        SceneParams(mode="variable", **{key: bad})


def test_law_break_is_refused_for_fixed_runs():
    with pytest.raises(InputError, match=r"SceneParams\.law_break_frac: expected 0 for a fixed-h run"):
        SceneParams(mode="fixed", law_break_frac=0.2)


def test_cli_passes_the_options_and_refuses_bad_ones(tmp_path):
    runner = CliRunner()
    out = tmp_path / "ok"
    args = ["synth", str(out), "--width", "320", "--height", "240", "--fps", "15", "--h", "0.5",
            "--duration", "2", "--codec", "png", "--mass-loss-frac", "0.2", "--sawtooth-cv", "0.1",
            "--partial-avalanche-frac", "0.2", "--pre-onset-slope-noise-deg", "0.3", "--json"]
    r = runner.invoke(app, args)
    assert r.exit_code == 0, r.output
    truth = json.loads(r.stdout)["truth"]
    assert truth["F_in_cm2_s"] == pytest.approx(0.8 * F) and truth["F_pour_cm2_s"] == F
    params = json.loads((out / "run.truth.json").read_text())["params"]
    assert (params["sawtooth_cv"], params["partial_avalanche_frac"],
            params["pre_onset_slope_noise_deg"]) == (0.1, 0.2, 0.3)
    bad = tmp_path / "bad"
    for opt, val, key in [("--sawtooth-cv", "2", "sawtooth_cv"),
                          ("--law-break-frac", "0.3", "law_break_frac")]:  # a fixed-h run
        r = runner.invoke(app, ["synth", str(bad), *args[2:-1], opt, val])
        assert r.exit_code == 1
        lines = [ln for ln in r.output.strip().splitlines() if ln]
        assert len(lines) == 1 and key in lines[0]
        assert not bad.exists() or not any(bad.iterdir())


def test_cli_variable_run_breaks_the_law(tmp_path):
    r = CliRunner().invoke(app, ["synth", str(tmp_path), "--h0", "8", "--law-break-frac", "0.3",
                            "--width", "320", "--height", "240", "--fps", "5", "--duration", "2",
                            "--codec", "png", "--json"])
    assert r.exit_code == 0, r.output
    doc = json.loads((tmp_path / "run.truth.json").read_text())
    assert doc["params"]["law_break_frac"] == 0.3
    assert doc["model"]["X_c_law_cm"] == doc["summary"]["X_c_law_cm"]
    assert doc["model"]["t_c_model_s"] is not None


def test_tiny_scene_is_fine_with_all_features_on():
    doc = simulate(**TINY, sawtooth_cv=0.2, partial_avalanche_frac=0.2, pre_onset_slope_noise_deg=0.3,
                   mass_loss_frac=0.1)
    assert doc["summary"]["regime"] == "continuous" and doc["summary"]["tc_ratio"] is None
