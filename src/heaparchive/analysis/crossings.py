"""The closed-form crossings of a variable-h run's h(X), h(t) with the fixed-h curves
(the formulas are explained in :mod:`.predict`)."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from heaparchive.errors import InputError

from .fits import LinearFit

__all__ = ["crossing_x_cm", "crossing_x_P_cm", "crossing_t_s", "crossing_t_origin"]


def _tan(theta_s_deg: Any) -> np.ndarray:
    th = np.asarray(theta_s_deg, dtype=float)
    if np.any((th <= 0) | (th >= 90)):
        raise InputError("theta_s_deg must lie in (0, 90)")
    return np.tan(np.radians(th))


def _out(a):
    a = np.asarray(a)
    return float(a) if a.ndim == 0 else a


def crossing_x_cm(a_cm_1: Any, h0_cm: Any, theta_s_deg: Any) -> float | np.ndarray:
    """Positive root X of a X^2 + tan(theta_s) X - h0 = 0 (cm), vectorised:
    X = 2 h0 / (T + sqrt(T^2 + 4 a h0)).  Requires a >= 0, h0 >= 0."""
    a = np.asarray(a_cm_1, dtype=float)
    h0 = np.asarray(h0_cm, dtype=float)
    if np.any(a < 0) or np.any(h0 < 0):
        raise InputError("crossing_x_cm needs a >= 0 and h0 >= 0")
    T = _tan(theta_s_deg)
    return _out(2.0 * h0 / (T + np.sqrt(T * T + 4.0 * a * h0)))


def crossing_x_P_cm(P_s_cm1_5: Any, F_in_cm2_s: Any, h0_cm: Any, theta_s_deg: Any) -> float | np.ndarray:
    """Root of X = P F sqrt(h0 - X tan(theta_s)) (cm), vectorised, in the form
    X = 2 h0 q / (T q + sqrt((T q)^2 + 4 h0)) with q = P F (stable for q -> 0 and q -> inf)."""
    P = np.asarray(P_s_cm1_5, dtype=float)
    F = np.asarray(F_in_cm2_s, dtype=float)
    h0 = np.asarray(h0_cm, dtype=float)
    if np.any(P < 0) or np.any(F < 0) or np.any(h0 < 0):
        raise InputError("crossing_x_P_cm needs P >= 0, F >= 0 and h0 >= 0")
    T = _tan(theta_s_deg)
    q = P * F
    Tq = T * q
    return _out(2.0 * h0 * q / (Tq + np.sqrt(Tq * Tq + 4.0 * h0)))


def _positive_root(B: float, C: float) -> float | None:
    """Unique positive root of s^2 + B s - C = 0 for C > 0 (None otherwise)."""
    if not (C > 0) or not math.isfinite(B) or not math.isfinite(C):
        return None
    # sqrt(B^2 + 4C) without overflow for huge |B|
    aB = abs(B)
    if aB > 1e150:
        root = aB * math.sqrt(1.0 + 4.0 * C / (aB * aB))
    else:
        root = math.sqrt(B * B + 4.0 * C)
    if B >= 0:
        s = 2.0 * C / (B + root)
    else:
        s = 0.5 * (root - B)
    return s if (math.isfinite(s) and s > 0) else None


def crossing_t_s(line: LinearFit | tuple[float, float], h0_cm: float, F_in_cm2_s: float,
                 theta_s_deg: float) -> tuple[float | None, float | None, str | None]:
    """Where h0 - sqrt(2 F t tan(theta_s)) meets t = b0 + b1 h.

    ``line`` is a :class:`LinearFit` (evaluated in centred form) or ``(b0, b1)``.
    Returns ``(t_s, h_cm at the crossing, None)`` or ``(None, None, reason)``."""
    if F_in_cm2_s <= 0 or not math.isfinite(F_in_cm2_s):
        raise InputError("F_in_cm2_s must be finite and > 0")
    T = float(_tan(theta_s_deg))
    k = math.sqrt(2.0 * F_in_cm2_s * T)
    if isinstance(line, LinearFit):
        b1 = line.slope_s_cm
        C = line.value_s(h0_cm)
    else:
        b0, b1 = float(line[0]), float(line[1])
        C = b0 + b1 * h0_cm
    B = b1 * k
    if not (C > 0):
        return None, None, (f"the fixed-h line gives t_c = {C:.4g} s <= 0 at h0 = {h0_cm:.4g} cm: "
                            "no crossing")
    s = _positive_root(B, C)
    if s is None:
        return None, None, "no real crossing of h(t) with the fixed-h t_c(h) line"
    h_c = h0_cm - k * s
    if h_c < 0:
        return None, None, (f"the crossing lies at h = {h_c:.4g} cm < 0 (heap would reach the "
                            "container first)")
    return s * s, h_c, None


def crossing_t_origin(slope_s_cm: Any, h0_cm: float, F_in_cm2_s: float, theta_s_deg: float):
    """Where h0 - sqrt(2 F t tan(theta_s)) meets the line through the origin t = slope h
    (slope > 0), vectorised: ``(t_s, h_cm, X_cm)`` at the crossing, X = (h0 - h) / tan.
    The crossing always exists and lies at 0 < h < h0: with s = sqrt(t), k = sqrt(2 F T),
    s^2 + slope k s - slope h0 = 0, s = 2 slope h0 / (slope k + sqrt((slope k)^2 + 4 slope h0))."""
    b = np.asarray(slope_s_cm, dtype=float)
    T = _tan(theta_s_deg)
    k = np.sqrt(2.0 * F_in_cm2_s * T)
    B, C = b * k, b * h0_cm
    s = 2.0 * C / (B + np.sqrt(B * B + 4.0 * C))
    h = h0_cm - k * s
    return _out(s * s), _out(h), _out(k * s / T)
