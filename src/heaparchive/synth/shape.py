"""The heap's closed-form shape pieces (pure numpy), shared by the kinematics
and the cycle schedule: the wedge G with its rounded apex, its area and the
inverse, the plateau's climbing front, and the mass-neutral lobe that
avalanches and slope fluctuations move along the surface.
"""

from __future__ import annotations

import math

import numpy as np

from heaparchive.definitions import THETA_FIT_RANGE

__all__ = ["R_MAX_CM", "R_FRAC", "FRONT_WIDTH_CM", "FRONT_STEP_CM", "wedge", "wedge_area",
           "wedge_area_inv", "smoothstep", "front_position", "lobe", "lobe_tilt"]

#: apex rounding: radius min(R_MAX, R_FRAC * X) of the parabolic cap at x = 0
R_MAX_CM = 0.4
R_FRAC = 0.3
#: width of the step-front face and height of its step (cm)
FRONT_WIDTH_CM = 0.15
FRONT_STEP_CM = 0.08


def _r0(X: np.ndarray) -> np.ndarray:
    return np.minimum(R_MAX_CM, R_FRAC * X)


def wedge(x: np.ndarray, X: np.ndarray) -> np.ndarray:
    """G(x; X): distance to the toe with a parabolic cap of radius r0 at the
    wall (C1 at r0), zero beyond the toe. A heap of slope theta is tan(theta) G."""
    r0 = np.maximum(_r0(X), 1e-12)
    lin = X - x
    cap = X - (x * x + r0 * r0) / (2.0 * r0)
    g = np.where(x < r0, cap, lin)
    return np.where((x >= 0) & (x <= X), np.maximum(g, 0.0), 0.0)


def wedge_area(X: np.ndarray) -> np.ndarray:
    """Area of G: X^2/2 - r0^2/6."""
    X = np.asarray(X, dtype=float)
    r0 = _r0(X)
    return X * X / 2.0 - r0 * r0 / 6.0


_X_KNEE = R_MAX_CM / R_FRAC
_A_KNEE = float(wedge_area(np.array(_X_KNEE)))


def wedge_area_inv(a: np.ndarray) -> np.ndarray:
    """X such that area of G(.; X) = a (closed form on both branches of r0)."""
    a = np.maximum(np.asarray(a, dtype=float), 0.0)
    big = np.sqrt(2.0 * (a + R_MAX_CM**2 / 6.0))
    small = np.sqrt(a / (0.5 - R_FRAC**2 / 6.0))
    return np.where(a >= _A_KNEE, big, small)


def smoothstep(s: np.ndarray) -> np.ndarray:
    s = np.clip(s, 0.0, 1.0)
    return s * s * (3.0 - 2.0 * s)


def lobe(x: np.ndarray, X: np.ndarray, amp: np.ndarray, pos: np.ndarray,
         sig: np.ndarray) -> np.ndarray:
    """Mass-neutral bump (broadcasting): sand taken from above `pos` and laid
    below it, amplitude `amp` (cm; negative moves sand uphill), tapered to zero
    within half a width of the toe X."""
    z = (x - pos) / sig
    taper = np.clip((X - x) / (0.5 * sig), 0.0, 1.0)
    return amp * (z * np.exp(0.5 - z * z) * math.sqrt(2.0)) * taper


def lobe_tilt(pos_frac: float, sig_frac: float) -> float:
    """Change of the measured tan(theta) (THETA_FIT_RANGE least squares) per cm
    of lobe amplitude on a heap of unit length, for a lobe at pos_frac * X
    with width sig_frac * X: tan changes by -amp * lobe_tilt / X."""
    lo, hi = THETA_FIT_RANGE
    xi = np.linspace(lo, hi, 601)
    b = lobe(xi, 1.0, 1.0, pos_frac, sig_frac)
    xm = xi - xi.mean()
    return float(np.sum(xm * (b - b.mean())) / np.sum(xm * xm))


def front_position(phi: np.ndarray, X: np.ndarray, dtan: np.ndarray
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
