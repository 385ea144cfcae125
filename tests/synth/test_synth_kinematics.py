"""The heap's evolution as numbers: mass, growth law, transition, staircase,
sawtooth, feeding rig."""

from __future__ import annotations

import math

import numpy as np
import pytest

from heaparchive.definitions import mean_slope_deg
from heaparchive.synth import SceneParams, simulate, transition_length
from heaparchive.synth.kinematics import PHASE_AVALANCHE, PHASE_PLATEAU, HeapKinematics
from heaparchive.synth.truth import build_model

THETA_S = 33.5


def _series(doc):
    return {k: np.array([np.nan if v is None else v for v in vals], dtype=float)
            for k, vals in doc["series"].items()}


def test_mass_conservation_every_frame(long_fixed_truth):
    s = _series(long_fixed_truth)
    t_open = long_fixed_truth["summary"]["t_open_s"]
    F = long_fixed_truth["summary"]["F_in_cm2_s"]
    grow = (s["t"] > 0.05) & (s["t"] <= t_open)
    assert np.allclose(s["area"][grow], F * s["t"][grow], rtol=1e-3)
    assert np.all(s["area"][s["t"] <= 0] == 0)
    after = s["t"] > t_open
    assert after.sum() > 10  # ~2 s of stationary heap
    assert np.allclose(s["area"][after], F * t_open, rtol=1e-3)
    assert np.ptp(s["X"][after]) == 0  # frozen


def test_rendered_profile_area_matches_on_the_truth_grid():
    p = SceneParams(h_cm=0.5, seed=5)
    m = build_model(p)
    for t in (0.3, 2.0, 4.0, 6.0, 9.0, 11.5):
        H, st, scale = m.kin.profile(t)
        assert np.trapezoid(H, m.kin.x) == pytest.approx(p.F_cm2_s * t, rel=1e-9)
        assert abs(scale - 1) < 2e-3  # the closed-form shape already nearly conserves mass
        assert H[m.kin.x > st.X[0] + 1e-9].max(initial=0) == 0  # nothing beyond the toe


def test_X_grows_as_sqrt_t_in_the_continuous_regime(long_fixed_truth):
    s = _series(long_fixed_truth)
    t_c = long_fixed_truth["summary"]["t_c_s"]
    sel = (s["t"] > 0.5) & (s["t"] < t_c)
    slope = np.polyfit(np.log(s["t"][sel]), np.log(s["X"][sel]), 1)[0]
    assert slope == pytest.approx(0.5, abs=0.03)
    assert np.all(np.diff(s["X"][s["t"] <= t_c]) >= 0)
    th = s["theta"][sel]
    assert THETA_S - 2.5 < th.min() < th.max() < THETA_S + 0.7  # slope rises slowly
    assert th[-1] > th[0] + 1.5


def test_fixed_transition_placed_by_the_law(long_fixed_truth):
    sm = long_fixed_truth["summary"]
    X_c = 3.27 * 2.68 * math.sqrt(1.5)
    assert sm["regime"] == "intermittent"
    assert sm["X_c_cm"] == pytest.approx(X_c, rel=1e-6)
    # mass conservation with the heap's slope at the transition
    theta_c = long_fixed_truth["model"]["theta_c_deg"]
    assert sm["t_c_s"] == pytest.approx(X_c**2 * math.tan(math.radians(theta_c)) / (2 * 2.68), rel=0.01)


def test_variable_transition_where_h_of_X_meets_the_law(long_variable_truth):
    sm = long_variable_truth["summary"]
    X = sm["X_c_cm"]
    h = 23.5 - X * math.tan(math.radians(THETA_S))
    assert X == pytest.approx(3.27 * 2.68 * math.sqrt(h), rel=1e-6)
    assert X == pytest.approx(transition_length("variable", 2.68, 3.27, THETA_S, h0_cm=23.5))
    s = _series(long_variable_truth)
    assert np.all(s["container_cm"] == 23.5)
    assert np.allclose(s["h"], 23.5 - s["apex"])


def test_no_transition_before_the_open_end_gives_a_lower_bound():
    doc = simulate(h_cm=12.0, fps=10.0, duration_s=300.0)  # X_c = 30.4 cm > 28 cm
    sm = doc["summary"]
    assert sm["regime"] == "continuous"
    assert sm["X_c_cm"] is None and sm["t_c_s"] is None and sm["theta_s_deg"] is None
    assert sm["X_c_min_cm"] == pytest.approx(28.0, abs=1e-6)
    assert sm["t_open_s"] is not None and sm["n_avalanches"] == 0


def test_video_ending_before_the_transition_is_continuous():
    doc = simulate(duration_s=10.0, fps=10.0)  # t_c ~ 14.5 s > 9 s of heap
    sm = doc["summary"]
    assert sm["regime"] == "continuous" and sm["X_c_cm"] is None
    assert sm["X_c_min_cm"] == pytest.approx(doc["series"]["X"][-1], rel=1e-6)
    assert sm["t_open_s"] is None
    assert doc["model"]["t_c_model_s"] == pytest.approx(14.49, abs=0.01)


def test_first_plateau_starts_at_t_c_and_X_is_a_staircase(long_fixed_truth):
    s = _series(long_fixed_truth)
    sm = long_fixed_truth["summary"]
    t_c, X_c = sm["t_c_s"], sm["X_c_cm"]
    av = long_fixed_truth["events"]["avalanches"]
    first = av[0]
    assert first["X_before"] == pytest.approx(X_c)
    before = s["t"] < t_c
    assert s["X"][before].max() < X_c
    plateau = (s["t"] >= t_c) & (s["t"] <= first["t_start"])
    assert plateau.sum() >= 3 and np.all(s["X"][plateau] == pytest.approx(X_c))
    assert s["X"][s["t"] > first["t_end"]].min() > X_c + 0.2
    assert np.all(np.diff(s["X"]) >= -1e-12)  # never recedes
    # staircase: X is constant on every plateau and jumps in every avalanche
    for a, b in zip(av[:-1], av[1:]):
        assert b["X_before"] == pytest.approx(a["X_after"])
        assert a["X_after"] > a["X_before"] + 0.2
        assert 0.15 <= a["t_end"] - a["t_start"] <= 0.6
    assert sm["n_avalanches"] == len(av)


def test_plateau_duration_is_the_time_to_steepen_the_heap():
    m = build_model(SceneParams(seed=11))
    sc = m.kin._sched
    for k in range(len(m.kin.avalanches)):
        X = sc["Xp"][k]
        dtan = math.tan(math.radians(sc["thi"][k])) - math.tan(math.radians(sc["tlo"][k]))
        need = dtan * (X * X / 2 - 0.4**2 / 6)  # area the steeper heap needs
        assert sc["tp1"][k] - sc["tp0"][k] == pytest.approx(need / 2.68, rel=1e-9)


def test_sawtooth_around_theta_s(long_fixed_truth, long_variable_truth):
    for doc in (long_fixed_truth, long_variable_truth):
        s = _series(doc)
        sm = doc["summary"]
        sel = (s["t"] >= sm["t_c_s"]) & (s["t"] <= sm["t_open_s"])
        th = s["theta"][sel]
        assert sm["theta_s_deg"] == pytest.approx(np.mean(th))
        assert sm["theta_s_deg"] == pytest.approx(THETA_S, abs=0.35)
        assert THETA_S - 2.0 < th.min() and th.max() < THETA_S + 2.5
        assert np.ptp(th) > 1.5  # it does oscillate


def test_slope_rises_through_a_plateau_and_drops_in_the_avalanche():
    m = build_model(SceneParams(seed=4))
    kin = m.kin
    for a in kin.avalanches[:5]:
        prev = [x for x in kin.avalanches if x.t_end < a.t_start]
        t0 = prev[-1].t_end if prev else kin.t_c
        ts = np.linspace(t0 + 1e-4, a.t_start - 1e-4, 25)
        th = []
        for t in ts:
            H, st, _ = kin.profile(t)
            assert st.phase[0] == PHASE_PLATEAU
            th.append(mean_slope_deg(kin.x, H, st.X[0]))
        assert th[-1] - th[0] > 0.8
        assert np.all(np.diff(th) > -0.35)  # the small step-front wobbles it a little
        H, st, _ = kin.profile(0.5 * (a.t_start + a.t_end))
        assert st.phase[0] == PHASE_AVALANCHE
        H1, st1, _ = kin.profile(a.t_end + 1e-4)
        assert mean_slope_deg(kin.x, H1, st1.X[0]) < th[-1] - 0.8


def test_step_front_climbs_uphill_during_a_plateau():
    kin = build_model(SceneParams(seed=4)).kin
    a = kin.avalanches[2]
    t0 = kin.avalanches[1].t_end
    us = [float(kin.state(t0 + f * (a.t_start - t0)).u[0]) for f in (0.1, 0.4, 0.7, 0.95)]
    assert us == sorted(us, reverse=True) and us[0] > 0.6 * a.X_before and us[-1] < 0.4 * a.X_before
    # a visible (uphill-facing) step at the front: the surface rises going downhill
    t = t0 + 0.6 * (a.t_start - t0)
    H, st, _ = kin.profile(t)
    u = float(st.u[0])
    i_up, i_down = np.searchsorted(kin.x, [u - 0.25, u + 0.02])
    line = H[i_up] - (kin.x[i_down] - kin.x[i_up]) * st.tan_a[0]
    assert H[i_down] - line > 0.05


def test_truth_theta_uses_the_shared_definition(long_fixed_truth):
    p = SceneParams.from_dict(long_fixed_truth["params"])
    m = build_model(p)
    s = _series(long_fixed_truth)
    for i in (50, 400, 900, 1300):
        H, st, _ = m.kin.profile(float(s["t"][i]))
        assert s["theta"][i] == pytest.approx(mean_slope_deg(m.kin.x, H, st.X[0]), abs=1e-5)
        assert s["apex"][i] == pytest.approx(H[0], abs=1e-5)


def test_fixed_h_rig_keeps_h_near_nominal(long_fixed_truth):
    s = _series(long_fixed_truth)
    sm = long_fixed_truth["summary"]
    cont = (s["t"] > 0) & (s["t"] <= sm["t_c_s"])
    assert sm["h_cm"] == pytest.approx(np.mean(s["h"][cont]))
    assert sm["h_cm"] == pytest.approx(1.5, rel=0.02)
    assert s["h"][cont].min() > 1.0 and s["h"][cont].max() < 2.0  # oscillates by ~ a step
    assert np.all(np.diff(s["container_cm"]) >= 0)
    assert np.all(s["h"] > 0)
    steps = [e for e in long_fixed_truth["events"]["rig"] if e["event"] == "motor_step"]
    assert len(steps) > 20


@pytest.mark.parametrize("h", [0.6, 4.0])
def test_fixed_h_mean_for_other_heights(h):
    doc = simulate(h_cm=h, fps=10.0)
    assert doc["summary"]["h_cm"] == pytest.approx(h, rel=0.03)


def test_explicit_laser_offset_is_used():
    doc = simulate(h_cm=2.0, laser_offset_cm=1.0, motor_step_cm=0.4, fps=10.0, duration_s=8)
    assert doc["model"]["laser_offset_cm"] == 1.0
    assert doc["summary"]["h_cm"] == pytest.approx(1.2, abs=0.05)  # offset + step / 2


def test_kinematics_do_not_depend_on_the_frame_rate():
    a = build_model(SceneParams(fps=10.0, seed=9))
    b = build_model(SceneParams(fps=37.0, seed=9))
    assert a.kin.avalanches == b.kin.avalanches
    assert a.track.events == b.track.events


def test_kinematics_refuse_nonsense():
    with pytest.raises(ValueError):
        HeapKinematics(F=0, X_c=1, theta_s_deg=33, length_cm=28, rng=np.random.default_rng())


def test_variable_feed_chokes_when_the_apex_reaches_the_outlet():
    # the demo's variable run: transition at ~12.6 cm, then the apex climbs to the outlet
    doc = simulate(mode="variable", F_cm2_s=2.0, h0_cm=12.0, fps=10.0, duration_s=300.0)
    sm, model = doc["summary"], doc["model"]
    assert model["stop_reason"] == "choked" and sm["t_open_s"] is None
    assert sm["regime"] == "intermittent"
    assert sm["X_c_cm"] == pytest.approx(transition_length("variable", 2.0, 3.27, THETA_S, h0_cm=12.0),
                                         rel=1e-6)
    s = _series(doc)
    t_stop = model["t_stop_s"]
    assert model["duration_s"] == pytest.approx(1.0 + t_stop + 2.0)
    assert s["h"].min() == pytest.approx(0.3, abs=0.01)
    after = s["t"] > t_stop
    assert np.allclose(s["area"][after], 2.0 * t_stop, rtol=1e-6) and after.sum() >= 19
    grow = (s["t"] > 0.05) & ~after
    assert np.allclose(s["area"][grow], 2.0 * s["t"][grow], rtol=1e-3)


def test_variable_feed_choking_before_the_transition():
    doc = simulate(mode="variable", F_cm2_s=6.0, h0_cm=3.0, fps=10.0)  # h(X_c) would be 0.05 cm
    sm = doc["summary"]
    assert doc["model"]["stop_reason"] == "choked"
    assert sm["regime"] == "continuous" and sm["X_c_cm"] is None
    assert sm["X_c_min_cm"] == pytest.approx(doc["series"]["X"][-1], rel=1e-6)
