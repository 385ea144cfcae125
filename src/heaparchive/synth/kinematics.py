"""How the heap evolves: a continuous-time, mass-conserving model (pure numpy).

The generator's ground truth lives here, so it is written from the physics
(see /work/shared/PHYSICS.md), not from what is easy to render:

* t = 0 when the first grains touch the floor. The side-view area is F t
  exactly until the heap stops growing: when the toe reaches the open end at
  x = L (the excess then leaves the cell), or, with a fixed container
  (`ceiling_cm`), when the apex comes within reach of the outlet and chokes
  the feed. The profile is frozen from then on.
* Continuous regime: a wedge-like heap, apex at the closed wall (x = 0,
  slightly rounded where the jet lands), toe at X, the slope rising slowly
  from theta_s - 2 deg to theta_s + 0.5 deg as X -> X_c. X = sqrt(2 A / tan)
  so X ~ t^(1/2).
* Transition at X_c from the paper's law (`transition_length`); t_c follows
  from mass conservation. "X first stops growing" is exactly t_c.
* Intermittent regime: a staircase. During a plateau X is fixed and mass
  accumulates: the surface below a front at u is already at the steep final
  line (theta_hi, pivoting about the toe); above it the old surface is raised
  uniformly, ending in a small uphill-facing step (the jammed deposit is
  thicker than the sheet flowing down to it, ~1 mm). The front climbs from
  the toe to the apex as grains keep coming. The plateau lasts exactly the
  time the flux needs to steepen the heap from theta_lo to theta_hi
  (~theta_s -+ 1 deg, seeded jitter), so the mean slope rises through it.
  Then a downhill avalanche (0.2-0.5 s, longer for longer heaps) rotates the
  surface back to theta_lo, extending X, with a mass-neutral lobe running
  down the slope.

Every profile is built from one closed-form shape and then scaled in height by
a factor within ~1e-3 of 1 so that its area on the x grid is exactly F t:
mass conservation holds at every frame, the toe (X) is untouched.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from heaparchive.synth.fluctuation import NOISE_POS, NOISE_SIG, SlopeNoise
from heaparchive.synth.schedule import SCHEDULE_KEYS, Avalanche, avalanche_X, build_schedule
from heaparchive.synth.spill import SpillCycles, build_spill
from heaparchive.synth.shape import (FRONT_WIDTH_CM, front_position, lobe, smoothstep, wedge,
                                     wedge_area)

__all__ = [
    "HeapKinematics",
    "HeapState",
    "Avalanche",
    "transition_length",
    "first_crossing",
    "PHASE_EMPTY",
    "PHASE_CONTINUOUS",
    "PHASE_PLATEAU",
    "PHASE_AVALANCHE",
]

PHASE_EMPTY, PHASE_CONTINUOUS, PHASE_PLATEAU, PHASE_AVALANCHE = 0, 1, 2, 3

#: continuous-regime slope: theta_s + D_LO at X = 0 rising linearly to theta_s + D_HI at X_c
D_LO_DEG, D_HI_DEG = -2.0, 0.5
#: fine x grid of the truth profile (cm)
DX_CM = 0.005


def transition_length(mode: str, F: float, P: float, theta_s_deg: float, *,
                      h_cm: float | None = None, h0_cm: float | None = None) -> float:
    """X_c from the paper's law X_c = P F sqrt(h).

    fixed: h is the (nominal) deposition height. variable: h(X) = h0 - X tan(theta_s)
    shrinks as the heap grows; X_c solves X = P F sqrt(h0 - X tan theta_s), i.e.
    X^2 + b X - c = 0 with b = (P F)^2 tan theta_s, c = (P F)^2 h0 (positive root).
    The caller compares X_c with the cell length: beyond it there is no transition.
    """
    k2 = (P * F) ** 2
    if mode == "fixed":
        assert h_cm is not None
        return P * F * math.sqrt(h_cm)
    assert h0_cm is not None
    b = k2 * math.tan(math.radians(theta_s_deg))
    c = k2 * h0_cm
    # numerically stable positive root of X^2 + b X - c = 0
    return 2.0 * c / (b + math.sqrt(b * b + 4.0 * c))


# ---------------------------------------------------------------- the state
@dataclass(frozen=True)
class HeapState:
    """Parameters of the heap's shape at some times (arrays of one shape).

    H(x) = tan_a G + (tan_b - tan_a) [r G + (1 - r)(X - u)] - step (1 - r) + lobe,
    with G = G(x; X) and r rising from 0 at u - FRONT_WIDTH to 1 at u: the
    plateau's front at u (steep line below it, raised old surface above it,
    an uphill-facing step of height `step`); lobe is a mass-neutral bump of
    amplitude lobe_amp centred at lobe_pos (avalanches).
    flow_* describe the flowing layer for the renderer (cm; taper 1 = wedge).
    """

    t: np.ndarray
    phase: np.ndarray
    X: np.ndarray
    tan_a: np.ndarray
    tan_b: np.ndarray
    u: np.ndarray
    step: np.ndarray
    lobe_amp: np.ndarray
    lobe_pos: np.ndarray
    lobe_sigma: np.ndarray
    flow_top: np.ndarray
    flow_end: np.ndarray
    flow_taper: np.ndarray
    frozen: np.ndarray

    def at(self, i: int) -> HeapState:
        """The state of one time, keeping array shapes (1,)."""
        return HeapState(**{k: np.asarray(v)[i : i + 1] for k, v in self.__dict__.items()})


class HeapKinematics:
    """The heap's evolution for given physics; deterministic for a given rng.

    Build it once (the avalanche schedule is drawn here), then evaluate
    `state(t)`, `profile(t, x)` or `apex(t)` at any times (t on the
    "since first grains" clock; t <= 0 is the empty cell).
    """

    def __init__(self, *, F: float, X_c: float, theta_s_deg: float, length_cm: float,
                 rng: np.random.Generator, ceiling_cm: float | None = None,
                 max_events: int = 200_000, sawtooth_cv: float = 0.0, partial_frac: float = 0.0,
                 slope_noise_deg: float = 0.0, noise_rng: np.random.Generator | None = None,
                 spill_s: float = 0.0, spill_rng: np.random.Generator | None = None) -> None:
        if F <= 0 or X_c <= 0 or length_cm <= 0:
            raise ValueError("F, X_c and length_cm must be > 0")
        self.F = float(F)
        self.X_c_law = float(X_c)
        self.theta_s = float(theta_s_deg)
        self.L = float(length_cm)
        self.x = np.linspace(0.0, self.L, int(round(self.L / DX_CM)) + 1)

        # continuous regime: slope rises linearly in X; invert area(X) by table
        X_end = min(self.X_c_law, self.L)
        self._Xtab = np.linspace(0.0, X_end, 8001)
        self._sqrtA = np.sqrt(self._cont_area(self._Xtab))
        self.transition = self.X_c_law < self.L
        if self.transition:
            self.X_c: float | None = self.X_c_law
            self.t_c: float | None = float(self._cont_area(np.array(self.X_c_law))) / self.F
            self.theta_c = self._cont_theta(np.array(self.X_c_law)).item()
            self._sched, self.avalanches, self.t_open = build_schedule(
                F=self.F, L=self.L, theta_s=self.theta_s, start=(self.t_c, self.X_c, self.theta_c),
                rng=rng, sawtooth_cv=sawtooth_cv, partial_frac=partial_frac, max_events=max_events)
        else:
            self.X_c = None
            self.t_c = None
            self.theta_c = float("nan")
            self.t_open = float(self._cont_area(np.array(self.L))) / self.F
            self._sched = {k: np.zeros(0) for k in SCHEDULE_KEYS}
            self.avalanches: list[Avalanche] = []
        self.noise: SlopeNoise | None = None
        if slope_noise_deg > 0:
            assert noise_rng is not None
            self.noise = SlopeNoise(slope_noise_deg, self.t_c if self.transition else self.t_open,
                                    noise_rng)
        #: when growth stops, and why ("open_end" or "choked")
        self.t_stop = self.t_open
        self.stop_reason = "open_end"
        self.t_choke = math.inf
        if ceiling_cm is not None:
            hit = self._first_apex_at(ceiling_cm)
            if hit is not None:
                self.t_choke = hit
                self.t_stop, self.stop_reason = hit, "choked"
        #: past the open end: the sawtooth at the lip (None: the heap freezes there)
        self.spill: SpillCycles | None = None
        if spill_s > 0 and self.stop_reason == "open_end":
            assert spill_rng is not None
            self.spill = self._spill_cycles(spill_s, spill_rng)

    def _spill_cycles(self, spill_s: float, rng: np.random.Generator) -> SpillCycles:
        """The spill from the open end on (`synth.spill`), continuing the avalanche that reached the lip."""
        sc, t_open = self._sched, self.t_open
        if self.transition and sc["tp1"].size:
            ta0, ta1, thi, tnx = (float(sc[k][-1]) for k in ("tp1", "ta1", "thi", "tlo_next"))
            th_open = float(avalanche_X(self.F, np.array(t_open), ta0, ta1 - ta0, thi, tnx)[1])
            th_end, t_av = tnx, ta1
        else:
            th_open = float(self._cont_theta(np.array(self.L)))
            th_end, t_av = th_open, t_open
        return build_spill(F=self.F, L=self.L, theta_s=self.theta_s, t_open=t_open, th_open=th_open,
                           th_end=th_end, t_end_avalanche=t_av, t_until=t_open + spill_s + 1.0, rng=rng)

    def _first_apex_at(self, level: float) -> float | None:
        """First time the apex reaches `level` before the open end. The apex
        rises monotonically through the continuous regime and through every
        plateau and drops in avalanches, so the first interval whose end
        reaches the level is found from the schedule and bisected."""
        sc = self._sched
        starts = np.concatenate([[0.0], sc["tp0"]])
        ends = np.concatenate([[self.t_c if self.t_c is not None else self.t_open], sc["tp1"]])
        reach = np.flatnonzero(self.apex(ends) >= level)
        if reach.size == 0:
            return None
        lo, hi = float(starts[reach[0]]), float(ends[reach[0]])
        if float(self.apex(np.array([lo]))[0]) >= level:
            return lo
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            if float(self.apex(np.array([mid]))[0]) >= level:
                hi = mid
            else:
                lo = mid
        return hi

    @property
    def transition_before_stop(self) -> bool:
        """True when the first plateau starts before the heap stops growing."""
        return self.t_c is not None and self.t_c < self.t_stop

    # continuous regime ------------------------------------------------------
    def _cont_theta(self, X: np.ndarray) -> np.ndarray:
        frac = np.clip(X / self.X_c_law, 0.0, 1.0)
        return self.theta_s + D_LO_DEG + (D_HI_DEG - D_LO_DEG) * frac

    def _cont_area(self, X: np.ndarray) -> np.ndarray:
        return np.tan(np.radians(self._cont_theta(X))) * wedge_area(X)

    def _cont_X(self, A: np.ndarray) -> np.ndarray:
        return np.interp(np.sqrt(np.maximum(A, 0.0)), self._sqrtA, self._Xtab)

    # evaluation ---------------------------------------------------------------
    def state(self, t: np.ndarray | float) -> HeapState:
        """Shape parameters at times t (any shape; frozen after t_stop)."""
        t_in = np.atleast_1d(np.asarray(t, dtype=float))
        frozen = t_in > self.t_stop
        te = np.minimum(t_in, self.t_stop)
        n = te.shape
        st = HeapState(t=t_in, phase=np.full(n, PHASE_EMPTY, dtype=np.int8), X=np.zeros(n), tan_a=np.zeros(n),
                       tan_b=np.zeros(n), u=np.zeros(n), step=np.zeros(n), lobe_amp=np.zeros(n),
                       lobe_pos=np.zeros(n), lobe_sigma=np.ones(n), flow_top=np.zeros(n),
                       flow_end=np.zeros(n), flow_taper=np.zeros(n), frozen=frozen)
        t_cont_end = self.t_c if self.t_c is not None else self.t_open
        cont = (te > 0) & (te <= t_cont_end)
        if np.any(cont):
            self._set_continuous(st, te[cont], cont)
        if self.t_c is not None and self._sched["tp0"].size:
            inter = te > t_cont_end
            if np.any(inter):
                self._set_intermittent(st, te[inter], np.flatnonzero(inter))
        # stopped: frozen profile; past the open end the excess flows over it and out
        if np.any(frozen):
            st.flow_top[frozen] = 0.1 if self.stop_reason == "open_end" else 0.0
            st.flow_end[frozen] = st.X[frozen]
            st.flow_taper[frozen] = 0.0
            st.lobe_amp[frozen] = 0.0
            if self.spill is not None:
                self._set_spill(st, t_in[frozen], frozen)
        return st

    def _set_spill(self, st: HeapState, ts: np.ndarray, idx: np.ndarray) -> None:
        """Past the open end with a spill: the toe at the lip, the slope on the spill's sawtooth."""
        th, spilling = self.spill.slope(ts)
        st.phase[idx] = np.where(spilling, PHASE_AVALANCHE, PHASE_PLATEAU)
        st.X[idx] = self.L
        st.tan_a[idx] = st.tan_b[idx] = np.tan(np.radians(th))
        st.u[idx] = 0.0
        st.step[idx] = 0.0
        st.flow_top[idx] = np.where(spilling, 0.25, 0.08)
        st.flow_end[idx] = self.L

    def _set_continuous(self, st: HeapState, tc: np.ndarray, cont: np.ndarray) -> None:
        """Fill `st` (in place) where `cont`, times `tc` in the continuous regime."""
        A = self.F * tc
        Xc = self._cont_X(A)
        th = self._cont_theta(Xc)
        st.phase[cont] = PHASE_CONTINUOUS
        st.X[cont] = Xc
        st.tan_a[cont] = st.tan_b[cont] = np.tan(np.radians(th))
        # flowing layer: a wedge, thick at the top, vanishing at the toe,
        # thinning towards delta_stop = 0.15 cm as X -> X_c
        dbar = np.clip(0.15 * np.sqrt(self.X_c_law / np.maximum(Xc, 1e-6)), 0.15, 0.4)
        st.flow_top[cont] = np.minimum(2.0 * dbar, 0.35 * Xc * st.tan_a[cont])
        st.flow_end[cont] = Xc
        st.flow_taper[cont] = 1.0
        if self.noise is not None:
            st.lobe_amp[cont] = self.noise.lobe_amp(tc, Xc, th)
            st.lobe_pos[cont] = NOISE_POS * Xc
            st.lobe_sigma[cont] = np.maximum(NOISE_SIG * Xc, 1e-6)

    def _set_intermittent(self, st: HeapState, ti: np.ndarray, idx: np.ndarray) -> None:
        """Fill `st` (in place) at indices `idx`, times `ti` after t_c (plateaus and avalanches)."""
        sc = self._sched
        k = np.clip(np.searchsorted(sc["tp0"], ti, side="right") - 1, 0, sc["tp0"].size - 1)
        in_plateau = ti <= sc["tp1"][k]
        # plateau: the front climbs from the toe (u = X) to the apex (u = 0)
        Xk = sc["Xp"][k]
        tlo = np.tan(np.radians(sc["tlo"][k]))
        thi = np.tan(np.radians(sc["thi"][k]))
        dur = np.maximum(sc["tp1"][k] - sc["tp0"][k], 1e-12)
        phi = np.clip((ti - sc["tp0"][k]) / dur, 0.0, 1.0)
        u_p, s_p = front_position(phi, Xk, thi - tlo)
        # avalanche
        Xa, tha, s = avalanche_X(self.F, ti, sc["tp1"][k], sc["ta1"][k] - sc["tp1"][k],
                                 sc["thi"][k], sc["tlo_next"][k])
        tan_av = np.tan(np.radians(tha))
        env = np.sin(np.pi * s)
        st.phase[idx] = np.where(in_plateau, PHASE_PLATEAU, PHASE_AVALANCHE)
        st.X[idx] = np.where(in_plateau, Xk, Xa)
        st.tan_a[idx] = np.where(in_plateau, tlo, tan_av)
        st.tan_b[idx] = np.where(in_plateau, thi, tan_av)
        st.u[idx] = np.where(in_plateau, u_p, 0.0)
        st.step[idx] = np.where(in_plateau, s_p, 0.0)
        sig = 0.6 + 0.03 * Xa
        st.lobe_amp[idx] = np.where(in_plateau, 0.0, (0.04 + 0.006 * Xa) * env)
        st.lobe_pos[idx] = np.where(in_plateau, 0.0, s * Xa)
        st.lobe_sigma[idx] = np.where(in_plateau, 1.0, sig)
        # flowing layer: thin sheet down to the front (plateau), thick
        # sheet down to the avalanche head (avalanche)
        st.flow_top[idx] = np.where(in_plateau, 0.08, 0.25)
        st.flow_end[idx] = np.where(in_plateau, u_p, np.minimum(s * Xa + sig, Xa))
        st.flow_taper[idx] = 0.0
        if np.any(sc["part"]):
            self._set_partial(st, ti, idx, k, in_plateau, phi)

    def _set_partial(self, st: HeapState, ti: np.ndarray, idx: np.ndarray, k: np.ndarray,
                     in_plateau: np.ndarray, phi: np.ndarray) -> None:
        """Overwrite partial avalanches (X fixed, the base line holding the
        area F t, a lobe running down to where it stops) and the burial of
        their lobe during the next plateau (its amplitude falls as phi rises)."""
        sc = self._sched
        part = ~in_plateau & (sc["part"][k] > 0)
        j, kp = idx[part], k[part]
        if j.size:
            X = sc["Xp"][kp]
            s = np.clip((ti[part] - sc["tp1"][kp]) / np.maximum(sc["ta1"][kp] - sc["tp1"][kp], 1e-12), 0, 1)
            st.X[j] = X
            st.tan_a[j] = st.tan_b[j] = self.F * ti[part] / wedge_area(X)
            st.lobe_amp[j] = sc["lamp"][kp] * smoothstep(s)
            st.lobe_pos[j] = s * sc["lpos"][kp]
            st.lobe_sigma[j] = sc["lsig"][kp]
            st.flow_end[j] = np.minimum(s * sc["lpos"][kp] + sc["lsig"][kp], X)
        buried = in_plateau & (sc["ramp"][k] != 0)
        j, kb = idx[buried], k[buried]
        st.lobe_amp[j] = sc["ramp"][kb] * (1.0 - phi[buried])
        st.lobe_pos[j] = sc["rpos"][kb]
        st.lobe_sigma[j] = sc["rsig"][kb]

    @staticmethod
    def shape(st: HeapState, x: np.ndarray) -> np.ndarray:
        """Unscaled profile H (cm) of states st (n,) at positions x (m,): (n, m)."""
        X = st.X[:, None]
        xx = np.asarray(x, dtype=float)[None, :]
        G = wedge(xx, X)
        u = st.u[:, None]
        H = st.tan_a[:, None] * G
        if np.any(st.tan_b != st.tan_a):
            r = np.clip((xx - u) / FRONT_WIDTH_CM + 1.0, 0.0, 1.0)
            inside = G > 0
            raise_ = (st.tan_b - st.tan_a)[:, None] * (r * G + (1.0 - r) * (X - u)) \
                - st.step[:, None] * (1.0 - r)
            H = H + np.where(inside, np.maximum(raise_, 0.0), 0.0)
        if np.any(st.lobe_amp != 0):
            bump = lobe(xx, X, st.lobe_amp[:, None], st.lobe_pos[:, None], st.lobe_sigma[:, None])
            H = np.where(G > 0, np.maximum(H + bump, 0.0), 0.0)
        return H

    @staticmethod
    def flow_depth(st: HeapState, x: np.ndarray) -> np.ndarray:
        """Thickness (cm) of the flowing layer at x, (n, m): a wedge down to the
        toe in the continuous regime, a uniform sheet down to the front or the
        avalanche head otherwise (used by the renderer only)."""
        xx = np.asarray(x, dtype=float)[None, :]
        end = np.maximum(st.flow_end[:, None], 1e-9)
        wedge = np.clip(1.0 - xx / end, 0.0, 1.0)
        sheet = (xx < end).astype(float)
        shape = np.where(st.flow_taper[:, None] > 0, wedge, sheet)
        return np.where(xx >= 0, st.flow_top[:, None] * shape, 0.0)

    def area_target(self, t: np.ndarray) -> np.ndarray:
        """F t until growth stops, then F t_stop (0 before t = 0), or with a spill what the lip keeps."""
        t = np.asarray(t, dtype=float)
        a = self.F * np.clip(t, 0.0, self.t_stop)
        if self.spill is not None:
            a = np.where(t > self.t_stop, self.spill.area(np.maximum(t, self.t_stop)), a)
        return a

    def profile(self, t: float, x: np.ndarray | None = None) -> tuple[np.ndarray, HeapState, float]:
        """Profile H(x) at time t on x (default: the fine truth grid), scaled so
        its trapezoid area on the truth grid is exactly F t. Returns
        (H, state, scale)."""
        st = self.state(t)
        Hg = self.shape(st, self.x)[0]
        a_num = float(np.trapezoid(Hg, self.x))
        a_tgt = float(self.area_target(np.asarray(t)))
        scale = a_tgt / a_num if a_num > 0 else 1.0
        if x is None:
            return Hg * scale, st, scale
        return self.shape(st, x)[0] * scale, st, scale

    def apex(self, t: np.ndarray) -> np.ndarray:
        """Heap height at the closed wall (cm), vectorised over t (unscaled shape:
        within ~1e-3 relative of the truth profile's H(0))."""
        st = self.state(t)
        return self.shape(st, np.zeros(1))[:, 0]


def first_crossing(f, t_from: float, t_end: float, level: float, *,
                   dt: float = 1e-3) -> float | None:
    """First time on the grid k*dt in [t_from, t_end] where f(t) >= level, or
    None. f is vectorised; it is sampled in growing windows so a long quiet
    stretch costs little and an early hit costs less."""
    i0 = int(np.ceil(t_from / dt - 1e-9))
    i_end = int(np.floor(t_end / dt + 1e-9))
    n = 256
    while i0 <= i_end:
        i1 = min(i0 + n, i_end + 1)
        tt = np.arange(i0, i1) * dt
        hit = np.flatnonzero(f(tt) >= level)
        if hit.size:
            return float(tt[hit[0]])
        i0 = i1
        n = min(n * 2, 1 << 16)
    return None
