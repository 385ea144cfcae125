"""The event catalog against fields with known answers: a surface field built
directly (known plateaus, fronts, avalanches, one partial avalanche), and the
same without the field."""

from __future__ import annotations

import math

import numpy as np
import pytest

from _event_field import CYCLES, DX, F_IN, FPS, T_C, build
from heaparchive.analysis.events import (EVENT_FIELDS, EventInputs, EventParams, event_columns, event_stats,
                                         events_from_columns, find_events)
from heaparchive.errors import InputError

FRAME = 1.0 / FPS


@pytest.fixture(scope="module")
def field():
    return build(seed=0)


def _inputs(f, surface=True, **kw):
    return EventInputs(f.t, f.X, f.theta, kw.pop("t_c", T_C), F_IN, 0.01, DX,
                       f.H if surface else None, f.x if surface else None)


def _tau(c):
    return (math.tan(math.radians(c.hi)) - math.tan(math.radians(c.lo))) * c.X ** 2 / (2 * F_IN)


def test_one_entry_per_avalanche_at_the_known_times(field):
    ev = find_events(_inputs(field))
    assert [list(e) for e in ev] == [list(EVENT_FIELDS)] * len(ev)
    assert len(ev) == len(CYCLES)
    for e, ts in zip(ev, field.starts):
        assert abs(e["t_s"] - ts) <= 2 * FRAME, (e["t_s"], ts)
    assert [e["partial"] for e in ev] == [c.dX == 0 for c in CYCLES]


def test_plateaus_steps_and_slopes(field):
    ev = find_events(_inputs(field))
    assert ev[0]["plateau_start_s"] == pytest.approx(T_C)
    for k, (e, c) in enumerate(zip(ev, CYCLES)):
        assert e["plateau_s"] == pytest.approx(c.plateau_s, abs=3 * FRAME), k
        assert e["dX_cm"] == pytest.approx(c.dX, abs=0.03), k
        assert e["theta_before_deg"] == pytest.approx(c.hi, abs=0.1), k
        if c.lo is not None:  # the mass-conservation duration of a plateau with a front
            assert e["plateau_mass_s"] == pytest.approx(_tau(c), rel=0.3), k
    # after a full avalanche the slope falls below its end value while the new front enters the fit window
    clean = build(seed=0, noise_cm=0.0, x_noise_cm=0.0)
    for k, (e, ts) in enumerate(zip(ev, field.starts)):
        nxt = field.starts[k + 1] if k + 1 < len(field.starts) else clean.t[-1]
        win = (clean.t > ts) & (clean.t < nxt)
        assert e["theta_after_deg"] == pytest.approx(float(np.min(clean.theta[win])), abs=0.1), k


def test_fronts_and_avalanches_on_the_surface_field(field):
    ev = find_events(_inputs(field))
    for k, (e, c) in enumerate(zip(ev, CYCLES)):
        # a smooth start and stop (smoothstep) is seen over 65-85 % of its length (docs/definitions.md)
        assert 0.6 * c.avalanche_s <= e["avalanche_s"] <= c.avalanche_s + FRAME, k
        runout = (c.X + c.dX) if c.dX else c.runout_frac * c.X
        assert e["avalanche_speed_cm_s"] == pytest.approx(runout / c.avalanche_s, rel=0.15), k
        if c.front:
            assert e["front_speed_cm_s"] == pytest.approx(c.X / c.plateau_s, rel=0.1), k
        else:  # the plateau after the partial avalanche fills the heap without a front
            assert e["front_speed_cm_s"] is None


def test_without_the_surface_field_the_fronts_are_null(field):
    with_f, without = find_events(_inputs(field)), find_events(_inputs(field, surface=False))
    assert [round(e["t_s"], 6) for e in without] == [round(e["t_s"], 6) for e in with_f]
    assert all(e["front_speed_cm_s"] is None and e["avalanche_speed_cm_s"] is None for e in without)
    for e, c in zip(without, CYCLES):
        if c.dX:  # a full avalanche lasts until X reaches its new level
            assert 0.6 * c.avalanche_s <= e["avalanche_s"] <= c.avalanche_s + FRAME
        else:     # a partial one cannot be timed from X
            assert e["avalanche_s"] is None and e["partial"] is True
    assert without[3]["plateau_start_s"] is None  # it starts where the partial avalanche ended: unknown


def test_no_transition_no_events_and_bad_input(field):
    assert find_events(_inputs(field, t_c=float("nan"))) == []
    assert find_events(_inputs(field, t_c=float(field.t[-1]) + 1)) == []
    with pytest.raises(InputError, match="theta"):
        EventInputs(field.t, field.X, field.theta[:-1], T_C, F_IN, 0.01, DX)
    with pytest.raises(InputError, match="surface"):
        EventInputs(field.t, field.X, field.theta, T_C, F_IN, 0.01, DX, field.H[:, :5], field.x)
    with pytest.raises(InputError, match="drop_sigmas"):
        EventParams(drop_sigmas=-1)


def test_a_coarse_tail_is_not_catalogued(field):
    keep = np.ones(field.t.size, bool)
    late = field.t > field.starts[2] + 0.5
    keep[late] = np.arange(late.sum()) % 10 == 0  # a coarse pass after a full-rate window
    f = type(field)(field.t[keep], field.x, field.H[keep], field.X[keep], field.theta[keep], field.cycles)
    ev = find_events(_inputs(f))
    assert len(ev) == 3 and ev[-1]["t_s"] < field.starts[2] + 0.5


def test_columns_roundtrip_and_statistics(field):
    ev = find_events(_inputs(field))
    cols = event_columns(ev)
    assert list(cols) == list(EVENT_FIELDS) and cols["partial"].dtype == np.int8
    assert events_from_columns(cols) == ev
    s = event_stats(ev)
    full = [e for e in ev if e["partial"] is False]
    assert s["n"] == 5 and s["n_partial"] == 1 and s["dX_cm"]["n"] == len(full)
    assert s["dX_cm"]["mean"] == pytest.approx(np.mean([e["dX_cm"] for e in full]))
    assert s["dX_cm"]["sd"] == pytest.approx(np.std([e["dX_cm"] for e in full], ddof=1))
    dth = [e["theta_before_deg"] - e["theta_after_deg"] for e in ev]
    assert s["dtheta_deg"]["mean"] == pytest.approx(np.mean(dth))
    assert s["front_speed_cm_s"]["n"] == 4
    assert event_stats([])["n"] == 0 and event_stats([])["dX_cm"] == {"n": 0, "mean": None, "sd": None}
