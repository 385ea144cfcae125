"""The heap's shape over time, as pure numpy (lengths in cm, times in s since the first grains, angles in deg).

Why its own geometry: the measuring code must not see the same heap twice.  Here the free surface is a
"rounded triangle" H(x) = tan(theta) * (sqrt(X^2 + r^2) - sqrt(x^2 + r^2)): straight far from the wall, flat
at the wall (the apex is rounded over about r, where the stream lands), meeting the floor at x = X.  Its area
has a closed form, so the area can be made to grow at exactly F_in (mass conservation) in every regime:

* continuous: the slope rises slowly with X (theta_c(X)) and X is solved from area(X, theta_c(X)) = F t;
* plateau (intermittent): X stalls; the incoming sand builds a layer that pivots about the toe (slope
  theta_lo -> theta_hi) behind a step front that starts at the toe and climbs uphill;
* avalanche: when the front is within x_trig of the wall, the slope falls to theta_hi - dtheta, the not yet
  climbed upper strip is filled in, and the toe moves forward, the area still exactly F t;
* open: the toe reached the open end; the heap is frozen (the sand that keeps coming leaves the cell).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

PHASES = ("empty", "continuous", "plateau", "avalanche", "open")
FRONT_WIDTH_CM = 0.08  # half-width (tanh scale) of the step front's face


def _prim(x, r):
    """Primitive of sqrt(x^2 + r^2)."""
    s = np.sqrt(x * x + r * r)
    return 0.5 * (x * s + r * r * np.arcsinh(x / r))


def rel_height(x, X, r):
    """R(x; X) = sqrt(X^2+r^2) - sqrt(x^2+r^2) for 0 <= x <= X, else 0: the surface per unit tan(theta)."""
    x = np.asarray(x, dtype=float)
    X = np.asarray(X, dtype=float)
    R = np.sqrt(X * X + r * r) - np.sqrt(x * x + r * r)
    return np.where((x <= X) & (X > 0), np.maximum(R, 0.0), 0.0)


def rel_integral(a, b, X, r):
    """Integral of R(x; X) over [a, b] (0 <= a <= b <= X)."""
    L = np.sqrt(X * X + r * r)
    return L * (b - a) - (_prim(b, r) - _prim(a, r))


def tri_area(X, tan_t, r):
    """Area of the rounded triangle of base X and slope tan_t."""
    return tan_t * rel_integral(0.0, X, X, r)


def _bisect(fun, lo, hi, target, n=60):
    """Vectorised bisection for an increasing fun: fun(x) = target on [lo, hi]."""
    lo = np.array(lo, dtype=float) * np.ones_like(np.asarray(target, dtype=float))
    hi = np.array(hi, dtype=float) * np.ones_like(lo)
    for _ in range(n):
        mid = 0.5 * (lo + hi)
        up = fun(mid) < target
        lo = np.where(up, mid, lo)
        hi = np.where(up, hi, mid)
    return 0.5 * (lo + hi)


def smooth_step(u):
    return 0.5 * (1.0 + np.tanh(u))


@dataclass
class Cycle:
    """One intermittent cycle: a plateau (front climbing) then an avalanche."""
    t_plateau: float
    t_avalanche: float
    t_end: float
    X: float          # base length during the plateau
    X_next: float     # base length after the avalanche
    theta_lo: float   # slope at the plateau start (deg)
    theta_hi: float   # slope behind the front (deg)
    theta_next: float  # slope after the avalanche (deg)
    x_trig: float     # the front's distance from the wall when the avalanche starts (cm)
    A_lo: float       # area at the plateau start


@dataclass
class HeapSchedule:
    """The whole history of one heap; `state(t)` gives the surface parameters at any times."""
    F: float
    r: float
    X_c: float
    theta_c_end: float
    theta_c_rise: float
    wiggle_deg: float
    wiggle_cm: float
    wiggle_phase: float
    length_cm: float
    cycles: list = field(default_factory=list)
    t_c: float = float("nan")
    t_open: float = float("inf")

    # --- continuous regime ---------------------------------------------------------------------------
    def theta_c(self, X):
        """Slope of the continuous regime as a function of the base length (deg): rises slowly to X_c."""
        u = np.clip(np.asarray(X, dtype=float) / self.X_c, 0.0, 1.0)
        return (self.theta_c_end - self.theta_c_rise * (1.0 - u) ** 1.5
                + self.wiggle_deg * np.sin(2 * np.pi * np.asarray(X) / self.wiggle_cm + self.wiggle_phase))

    def cont_area(self, X):
        return tri_area(X, np.tan(np.radians(self.theta_c(X))), self.r)

    def cont_X(self, A):
        """Base length of the continuous regime for an area A (monotone in X, so bisection is safe)."""
        return _bisect(self.cont_area, 0.0, max(self.X_c, self.length_cm) * 1.5, A)

    # --- evaluation ------------------------------------------------------------------------------------
    def state(self, t):
        """Surface parameters at times t (array).  Returns a dict of arrays:
        phase (index in PHASES), X (toe), tan (main slope), c1, X1, xf (climbing layer), c2, X2, xg (the
        avalanche's fading upper strip); H(x) = tan R(x;X) + c1 R(x;X1) S((x-xf)/w) + c2 R(x;X2) (1-S((x-xg)/w))."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        te = np.minimum(t, self.t_open)
        n = t.size
        z = np.zeros(n)
        st = {"phase": np.zeros(n, dtype=int), "X": z.copy(), "tan": z.copy(), "c1": z.copy(), "X1": z.copy(),
              "xf": z.copy(), "c2": z.copy(), "X2": z.copy(), "xg": z.copy()}
        A = self.F * np.maximum(te, 0.0)
        cont = (te > 0) & ~(te >= self.t_c)
        if cont.any():
            X = self.cont_X(A[cont])
            st["phase"][cont] = 1
            st["X"][cont] = X
            st["tan"][cont] = np.tan(np.radians(self.theta_c(X)))
        for cy in self.cycles:
            pl = (te >= cy.t_plateau) & (te < cy.t_avalanche)
            if pl.any():
                tlo, thi = np.tan(np.radians(cy.theta_lo)), np.tan(np.radians(cy.theta_hi))
                d = thi - tlo
                need = (A[pl] - cy.A_lo) / d
                # G(xf) = integral of R over [xf, X] decreases with xf: solve on -xf
                xf = -_bisect(lambda m: rel_integral(-m, cy.X, cy.X, self.r), -cy.X, -cy.x_trig, need)
                st["phase"][pl] = 2
                st["X"][pl] = cy.X
                st["tan"][pl] = tlo
                st["c1"][pl] = d
                st["X1"][pl] = cy.X
                st["xf"][pl] = xf
            av = (te >= cy.t_avalanche) & (te < cy.t_end)
            if av.any():
                tlo, thi = np.tan(np.radians(cy.theta_lo)), np.tan(np.radians(cy.theta_hi))
                d = thi - tlo
                tau = (te[av] - cy.t_avalanche) / (cy.t_end - cy.t_avalanche)
                th = cy.theta_hi + (3 * tau ** 2 - 2 * tau ** 3) * (cy.theta_next - cy.theta_hi)
                tn = np.tan(np.radians(th))
                A_def = -d * rel_integral(0.0, cy.x_trig, cy.X, self.r)
                A_tri = A[av] - (1.0 - tau) * A_def
                X = _bisect(lambda x: tri_area(x, tn, self.r), 0.0, self.length_cm * 2, A_tri)
                st["phase"][av] = 3
                st["X"][av] = X
                st["tan"][av] = tn
                st["c2"][av] = -(1.0 - tau) * d
                st["X2"][av] = cy.X
                st["xg"][av] = cy.x_trig
        st["phase"][t >= self.t_open] = 4
        return st

    def surface(self, st, x, i=None):
        """Heights H(x) of the states st (all, as rows) or of state i only, at positions x (cm)."""
        if i is not None:
            st = {k: v[i:i + 1] for k, v in st.items()}
        x = np.asarray(x, dtype=float)[None, :]
        g = lambda k: st[k][:, None]
        w = FRONT_WIDTH_CM
        H = g("tan") * rel_height(x, g("X"), self.r)
        if np.any(st["c1"]):
            H = H + g("c1") * rel_height(x, g("X1"), self.r) * smooth_step((x - g("xf")) / w)
        if np.any(st["c2"]):
            H = H + g("c2") * rel_height(x, g("X2"), self.r) * (1.0 - smooth_step((x - g("xg")) / w))
        H = np.maximum(H, 0.0)
        return H[0] if i is not None else H

    def apex(self, t):
        st = self.state(t)
        return self.surface(st, np.zeros(1))[:, 0]

    def toe(self, t):
        return self.state(t)["X"]


def build_schedule(F, X_c, theta_s, rng, *, t_needed, length_cm=28.0, r=0.4, theta_c_rise=3.0,
                   theta_c_end=None, dtheta_range=(1.0, 2.0), avalanche_speed=(25.0, 40.0)):
    """Draw a heap history: continuous up to X_c, then cycles until t_needed (or the toe reaches the end)."""
    if theta_c_end is None:
        theta_c_end = theta_s - rng.uniform(0.1, 0.5)
    sch = HeapSchedule(F=F, r=r, X_c=X_c, theta_c_end=theta_c_end, theta_c_rise=theta_c_rise,
                       wiggle_deg=rng.uniform(0.02, 0.06), wiggle_cm=rng.uniform(1.5, 3.0),
                       wiggle_phase=rng.uniform(0, 2 * np.pi), length_cm=length_cm)
    if X_c >= length_cm:  # the toe reaches the open end in the continuous regime
        sch.t_c = float("inf")
        sch.t_open = float(sch.cont_area(length_cm) / F)
        return sch
    sch.t_c = float(sch.cont_area(X_c) / F)
    t, X, th_lo = sch.t_c, X_c, float(sch.theta_c(X_c))
    while t < t_needed:
        dth = rng.uniform(*dtheta_range)
        th_hi = max(theta_s + 0.5 * dth + rng.normal(0.0, 0.15), th_lo + 0.6)
        x_trig = min(rng.uniform(0.5, 1.5), 0.25 * X)
        d = np.tan(np.radians(th_hi)) - np.tan(np.radians(th_lo))
        A_lo = F * t
        t_av = t + d * rel_integral(x_trig, X, X, r) / F
        T_av = float(np.clip(X / rng.uniform(*avalanche_speed), 0.2, 0.8))
        th_next = th_hi - dth
        X_next = float(_bisect(lambda x: tri_area(x, np.tan(np.radians(th_next)), r), 0.0, 2 * length_cm,
                               np.array(F * (t_av + T_av))))
        sch.cycles.append(Cycle(t, float(t_av), t_av + T_av, X, X_next, th_lo, th_hi, th_next, x_trig, A_lo))
        if X_next >= length_cm:  # the toe reaches the open end during this avalanche
            lo, hi = t_av, t_av + T_av
            for _ in range(60):
                mid = 0.5 * (lo + hi)
                if sch.toe(np.array([mid]))[0] < length_cm:
                    lo = mid
                else:
                    hi = mid
            sch.t_open = float(hi)
            break
        t, X, th_lo = t_av + T_av, X_next, th_next
    return sch


def solve_X_c_variable(P, F, h0, theta_c, r):
    """Variable-h run: X_c where X = P F sqrt(h0 - apex(X)) (apex of the continuous heap at base X)."""
    def g(X):
        ap = np.tan(np.radians(theta_c(X))) * (np.sqrt(X * X + r * r) - r)
        return X - P * F * np.sqrt(np.maximum(h0 - ap, 0.0))
    lo, hi = 0.0, 200.0
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        if g(mid) < 0:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)
