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

#: apex rounding: radius min(R_MAX, R_FRAC * X) of the parabolic cap at x = 0
R_MAX_CM = 0.4
R_FRAC = 0.3
#: continuous-regime slope: theta_s + D_LO at X = 0 rising linearly to theta_s + D_HI at X_c
D_LO_DEG, D_HI_DEG = -2.0, 0.5
#: intermittent sawtooth: theta_hi ~ theta_s + SAW, theta_lo ~ theta_s - SAW, jitter std
SAW_DEG, SAW_JITTER_DEG = 1.0, 0.2
#: the rise is slow while the front is below the fit window and fast near the
#: apex, so the sawtooth is skewed; its extremes are shifted up by this much so
#: that its time mean (the paper's theta_s) is theta_s
SAW_BIAS_DEG = 0.45
#: width of the step-front face and height of its step (cm)
FRONT_WIDTH_CM = 0.15
FRONT_STEP_CM = 0.08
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


# ---------------------------------------------------------------- the shape
def _r0(X: np.ndarray) -> np.ndarray:
    return np.minimum(R_MAX_CM, R_FRAC * X)


def _shape(x: np.ndarray, X: np.ndarray) -> np.ndarray:
    """G(x; X): distance to the toe with a parabolic cap of radius r0 at the
    wall (C1 at r0), zero beyond the toe. A heap of slope theta is tan(theta) G."""
    r0 = np.maximum(_r0(X), 1e-12)
    lin = X - x
    cap = X - (x * x + r0 * r0) / (2.0 * r0)
    g = np.where(x < r0, cap, lin)
    return np.where((x >= 0) & (x <= X), np.maximum(g, 0.0), 0.0)


def _shape_area(X: np.ndarray) -> np.ndarray:
    """Area of G: X^2/2 - r0^2/6."""
    X = np.asarray(X, dtype=float)
    r0 = _r0(X)
    return X * X / 2.0 - r0 * r0 / 6.0


_X_KNEE = R_MAX_CM / R_FRAC
_A_KNEE = float(_shape_area(np.array(_X_KNEE)))


def _shape_area_inv(a: np.ndarray) -> np.ndarray:
    """X such that area of G(.; X) = a (closed form on both branches of r0)."""
    a = np.maximum(np.asarray(a, dtype=float), 0.0)
    big = np.sqrt(2.0 * (a + R_MAX_CM**2 / 6.0))
    small = np.sqrt(a / (0.5 - R_FRAC**2 / 6.0))
    return np.where(a >= _A_KNEE, big, small)


def _smoothstep(s: np.ndarray) -> np.ndarray:
    s = np.clip(s, 0.0, 1.0)
    return s * s * (3.0 - 2.0 * s)


# ---------------------------------------------------------------- the state
@dataclass(frozen=True)
class Avalanche:
    """One downhill avalanche (times on the t clock, s)."""

    t_start: float
    t_end: float
    X_before: float
    X_after: float
    theta_hi_deg: float
    theta_lo_deg: float

    def to_dict(self) -> dict[str, float]:
        return {k: round(float(v), 6) for k, v in self.__dict__.items()}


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
                 max_events: int = 200_000) -> None:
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
            self._build_schedule(rng, max_events)
        else:
            self.X_c = None
            self.t_c = None
            self.theta_c = float("nan")
            self.t_open = float(self._cont_area(np.array(self.L))) / self.F
            self._sched = {k: np.zeros(0) for k in (
                "tp0", "tp1", "Xp", "tlo", "thi", "ta1", "Xa1", "tlo_next")}
            self.avalanches: list[Avalanche] = []
        #: when growth stops, and why ("open_end" or "choked")
        self.t_stop = self.t_open
        self.stop_reason = "open_end"
        self.t_choke = math.inf
        if ceiling_cm is not None:
            hit = self._first_apex_at(ceiling_cm)
            if hit is not None:
                self.t_choke = hit
                self.t_stop, self.stop_reason = hit, "choked"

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
        return np.tan(np.radians(self._cont_theta(X))) * _shape_area(X)

    def _cont_X(self, A: np.ndarray) -> np.ndarray:
        return np.interp(np.sqrt(np.maximum(A, 0.0)), self._sqrtA, self._Xtab)

    # intermittent schedule --------------------------------------------------
    def _build_schedule(self, rng: np.random.Generator, max_events: int) -> None:
        """Draw the plateau/avalanche sequence from t_c until the toe passes L."""
        F, L, ts = self.F, self.L, self.theta_s
        t, X, th_lo = float(self.t_c), float(self.X_c), float(self.theta_c)
        tp0, tp1, Xp, tlo, thi, ta1, Xa1, tlo_next = ([] for _ in range(8))
        self.avalanches = []
        self.t_open = math.inf
        for k in range(max_events):
            th_hi = ts + SAW_BIAS_DEG + SAW_DEG + SAW_JITTER_DEG * float(rng.standard_normal())
            th_hi = max(th_hi, th_lo + 0.3)
            tau_p = (math.tan(math.radians(th_hi)) - math.tan(math.radians(th_lo))) \
                * float(_shape_area(np.array(X))) / F
            ta0 = t + tau_p
            # avalanche duration: front crossing the slope at ~50-100 cm/s
            tau_a = min(max(0.1 + 0.012 * X, 0.2), 0.5) * (1.0 + 0.15 * float(rng.standard_normal()))
            tau_a = min(max(tau_a, 0.15), 0.6)
            th_next = ts + SAW_BIAS_DEG - SAW_DEG + SAW_JITTER_DEG * float(rng.standard_normal())
            th_next = min(th_next, th_hi - 0.5)
            X_next = float(_shape_area_inv(F * (ta0 + tau_a) / math.tan(math.radians(th_next))))
            tp0.append(t); tp1.append(ta0); Xp.append(X); tlo.append(th_lo); thi.append(th_hi)
            ta1.append(ta0 + tau_a); Xa1.append(X_next); tlo_next.append(th_next)
            self.avalanches.append(Avalanche(ta0, ta0 + tau_a, X, X_next, th_hi, th_next))
            if X_next >= L:
                self.t_open = self._avalanche_time_at(ta0, tau_a, th_hi, th_next, L)
                break
            t, X, th_lo = ta0 + tau_a, X_next, th_next
        else:  # pragma: no cover - guarded by validation ranges
            raise RuntimeError("intermittent schedule did not reach the open end")
        self._sched = {k: np.asarray(v, dtype=float) for k, v in dict(
            tp0=tp0, tp1=tp1, Xp=Xp, tlo=tlo, thi=thi, ta1=ta1, Xa1=Xa1,
            tlo_next=tlo_next).items()}

    def _avalanche_X(self, t, ta0, tau_a, th_hi, th_lo):
        s = (t - ta0) / tau_a
        th = th_hi + (th_lo - th_hi) * _smoothstep(s)
        return _shape_area_inv(self.F * t / np.tan(np.radians(th))), th, np.clip(s, 0, 1)

    def _avalanche_time_at(self, ta0, tau_a, th_hi, th_lo, X_target) -> float:
        lo, hi = ta0, ta0 + tau_a
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            if float(self._avalanche_X(np.array(mid), ta0, tau_a, th_hi, th_lo)[0]) < X_target:
                lo = mid
            else:
                hi = mid
        return 0.5 * (lo + hi)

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
        return st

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
        u_p, s_p = _front_position(phi, Xk, thi - tlo)
        # avalanche
        Xa, tha, s = self._avalanche_X(ti, sc["tp1"][k], sc["ta1"][k] - sc["tp1"][k],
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

    @staticmethod
    def shape(st: HeapState, x: np.ndarray) -> np.ndarray:
        """Unscaled profile H (cm) of states st (n,) at positions x (m,): (n, m)."""
        X = st.X[:, None]
        xx = np.asarray(x, dtype=float)[None, :]
        G = _shape(xx, X)
        u = st.u[:, None]
        H = st.tan_a[:, None] * G
        if np.any(st.tan_b != st.tan_a):
            r = np.clip((xx - u) / FRONT_WIDTH_CM + 1.0, 0.0, 1.0)
            inside = G > 0
            raise_ = (st.tan_b - st.tan_a)[:, None] * (r * G + (1.0 - r) * (X - u)) \
                - st.step[:, None] * (1.0 - r)
            H = H + np.where(inside, np.maximum(raise_, 0.0), 0.0)
        if np.any(st.lobe_amp > 0):
            sig = st.lobe_sigma[:, None]
            z = (xx - st.lobe_pos[:, None]) / sig
            taper = np.clip((X - xx) / (0.5 * sig), 0.0, 1.0)
            lobe = st.lobe_amp[:, None] * (z * np.exp(0.5 - z * z) * math.sqrt(2.0)) * taper
            H = np.where(G > 0, np.maximum(H + lobe, 0.0), 0.0)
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
        """F t until growth stops, then F t_stop (0 before t = 0)."""
        return self.F * np.clip(np.asarray(t, dtype=float), 0.0, self.t_stop)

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


def _front_position(phi: np.ndarray, X: np.ndarray, dtan: np.ndarray
                    ) -> tuple[np.ndarray, np.ndarray]:
    """Front position u and step height when a fraction phi of the plateau's
    mass has arrived (straight-heap approximation; the exact area is restored
    by the profile scaling).

    Deposit area with the front at u: dtan (X - u)^2 / 2 while the step is
    still growing (u > u1 = X - S/dtan), dtan (X^2 - u^2)/2 - S u after; the
    total dtan X^2 / 2 is reached at u = 0. Both branches invert in closed form.
    """
    S = FRONT_STEP_CM
    dtan = np.maximum(dtan, 1e-12)
    A = np.clip(phi, 0.0, 1.0) * dtan * X * X / 2.0
    u1 = np.maximum(X - S / dtan, 0.0)
    A1 = dtan * (X - u1) ** 2 / 2.0
    u_near = X - np.sqrt(2.0 * A / dtan)
    disc = np.maximum(S * S - dtan * (2.0 * A - dtan * X * X), 0.0)
    u_far = (-S + np.sqrt(disc)) / dtan
    u = np.clip(np.where(A <= A1, u_near, u_far), 0.0, X)
    step = np.minimum(S, dtan * (X - u))
    return u, step
