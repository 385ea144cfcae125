"""The self-checks run by `heaparchive.analysis.quality.run_quality`. Each takes
the `QualityInputs` and returns a `Check` (or None when it does not apply to
the run). Thresholds come from the run's own noise and resolution; the
reasons are in docs/definitions.md ("Quality flags")."""

from __future__ import annotations

import math

import numpy as np

from heaparchive.analysis.quality import Check, QualityInputs
from heaparchive.analysis.series_fit import noise_sigma, robust_line
from heaparchive.analysis.uncertainty import SQRT12, FIT_SKIP_S, ac_factor, lag1_rho, robust_slope, sawtooth_sd, window
from heaparchive.measure.calibration_limits import DISAGREE_DEG, DISAGREE_PX, bow_limit_px
from heaparchive.measure.perspective import HOW_TO_CALIBRATE

__all__ = ["CHECKS"]

MIN_REGIME_S = 2.0  # a regime shorter than this gives no usable rate


def _fin(*vals) -> bool:
    return all(v is not None and math.isfinite(v) for v in vals)


def h_vs_feed(q: QualityInputs) -> Check | None:
    """Fixed runs: the measured mean h against the metadata's feed.h_cm."""
    h, want = q.run.h_cm, q.feed_h_cm
    if q.feed_mode != "fixed" or not _fin(h, want):
        return None
    se = q.stderr("h_cm_stderr")
    thr = max(0.2, 3.0 * se) if _fin(se) else 0.2
    diff = abs(h - want)
    return Check("h_vs_feed", diff, thr, diff <= thr,
                 f"measured h {h:.2f} cm differs from feed.h_cm {want:.2f} cm by {diff:.2f} cm (> {thr:.2f})")


def mass_balance(q: QualityInputs) -> Check | None:
    """F_in of the continuous regime against the area growth rate of the
    intermittent regime (sand keeps coming in at F_in; avalanches move it)."""
    r = q.run
    if not _fin(r.t_c_s, r.F_in_cm2_s) or r.F_in_cm2_s <= 0:
        return None
    end = r.t_end_s if _fin(r.t_end_s) else float(r.t[-1])
    t, a = window(r, r.t_c_s, end, "area")
    if t.size < 5 or t[-1] - t[0] < MIN_REGIME_S:
        return None
    fit, se_i = robust_slope(t, a)
    if fit is None:
        return None
    se_f = q.stderr("F_in_cm2_s_stderr")
    se = math.hypot(se_f if _fin(se_f) else 0.0, se_i if _fin(se_i) else 0.0)
    rel = abs(fit.slope - r.F_in_cm2_s) / r.F_in_cm2_s
    thr = max(0.05, 3.0 * se / r.F_in_cm2_s)
    return Check("mass_balance", rel, thr, rel <= thr,
                 f"area grows at {fit.slope:.3g} cm2/s after t_c against F_in {r.F_in_cm2_s:.3g} cm2/s before "
                 f"({100 * rel:.1f} % apart, > {100 * thr:.1f} %)")


def _triangle_fit(q: QualityInputs):
    """Least squares Y = X^2 tan(theta) / 2 = a + b t over [t0 + 0.3 s, t_c]
    (theta: its robust line over the window, so that the slope's slow rise in
    the continuous regime does not bend the law, nor its noise enter):
    (t, X, tan, residuals, a, b, cov) or None."""
    r = q.run
    t, X, th = window(r, FIT_SKIP_S, r.continuous_end_s, "X", "theta")
    if t.size < 10 or t[-1] - t[0] < 1.0:
        return None
    line = robust_line(t, th, k=3.0)
    th_l = line.at(t) if line is not None else np.full(t.size, np.median(th))
    tan = np.tan(np.radians(np.clip(th_l, 1.0, 89.0)))
    Y = 0.5 * X * X * tan
    M = np.stack([np.ones_like(t), t], axis=1)
    sol, *_ = np.linalg.lstsq(M, Y, rcond=None)
    res = Y - M @ sol
    s2 = float(res @ res) / max(t.size - 2, 1)
    cov = s2 * np.linalg.inv(M.T @ M) * ac_factor(lag1_rho(res)) ** 2
    return t, X, tan, res, float(sol[0]), float(sol[1]), cov


def _inliers(r: np.ndarray, k: float = 5.0) -> np.ndarray:
    """Residuals within k robust sigma (1.4826 MAD) of their median."""
    mad = 1.4826 * float(np.median(np.abs(r - np.median(r))))
    return np.abs(r - np.median(r)) <= k * max(mad, 1e-12)


def _robust_spread(M: np.ndarray, Y: np.ndarray, keep: np.ndarray) -> float:
    """Robust sigma (1.4826 MAD) of Y about its least-squares fit on the columns of M over `keep` (the
    inliers of a first fit), refitted without the residuals beyond 5 robust sigma: X is a regressor, and a
    moment of a few frames where X is wrong (a hand in front of the toe) must not pull the fit, and with it
    every residual."""
    spread = float("inf")
    for _ in range(3):
        sol, *_ = np.linalg.lstsq(M[keep], Y[keep], rcond=None)
        r = Y - M @ sol
        spread = 1.4826 * float(np.median(np.abs(r[keep] - np.median(r[keep]))))
        new = np.abs(r - np.median(r[keep])) <= 5.0 * max(spread, 1e-12)
        if new.sum() < M.shape[1] + 3 or np.array_equal(new, keep):
            break
        keep = new
    return spread


def sqrt_law(q: QualityInputs) -> list[Check] | None:
    """Before the transition the heap is a triangle growing at F_in:
    X^2 tan(theta) / 2 is linear in t (X ~ sqrt(t)). The rms residual of that
    line against the noise X tan(theta) sigma_X that X's own noise gives it, and
    the line's zero against the area's t0. The spread of the residuals is their
    robust sigma (1.4826 MAD): a departure of the law moves most of them, while a
    moment of a few frames (a hand in front of the cell) must not raise the flag."""
    fit = _triangle_fit(q)
    if fit is None:
        return None
    r = q.run
    t, X, tan, res, a, b, cov = fit
    sig = math.hypot(r.X_sigma_cm if _fin(r.X_sigma_cm) else 0.0, r.pixel_cm / SQRT12)
    expected = float(np.sqrt(np.mean((X * tan * sig) ** 2)))
    # the spread about a + b t + c X: a heap rounded under the stream, or a toe measured a constant delta
    # off, adds a term in X to X^2 tan(theta) / 2 (A = X^2 tan/2 - c X + ...), smooth and harmless (on the
    # second generator, rounded tops flagged 2 of 14 runs within every target at 33-40 px/cm); a toe that
    # stalls, jumps or hides for a while still breaks it
    Y = res + a + b * t  # X^2 tan(theta) / 2, as `_triangle_fit` fitted it
    spread = _robust_spread(np.stack([np.ones_like(t), t, X], axis=1), Y, _inliers(res))
    ratio = spread / expected if expected > 0 else float("inf")
    out = [Check("sqrt_law", ratio, 3.0, ratio <= 3.0,
                 f"X^2 tan(theta) / 2 departs from a + b t + c X by {ratio:.1f} times the noise of X before t_c "
                 "(robust spread, > 3)")]
    if b > 0:
        t0x = -a / b
        g = np.array([-1.0 / b, a / (b * b)])  # d t0x / d(a, b)
        se = float(math.sqrt(max(g @ cov @ g, 0.0)))
        # the line is fitted from FIT_SKIP_S on (before it the jet and the heap are not yet a triangle): its
        # zero is an extrapolation across that gap, good to about half of it
        thr = max(3.0 * se, 3.0 * r.frame_interval_s, 0.5 * FIT_SKIP_S)
        out.append(Check("sqrt_law_t0", abs(t0x), thr, abs(t0x) <= thr,
                         f"the X^2 line starts at t = {t0x:+.2f} s, the area at t = 0 (> {thr:.2f} s apart)"))
    return out


def early_transition(q: QualityInputs) -> Check | None:
    """A transition of a few jet widths, a few pixels or a few frames is a
    detection on a heap that barely exists, not the staircase's onset."""
    r = q.run
    if not _fin(r.X_c_cm, r.t_c_s):
        return None
    x_min = max(1.0, 20.0 * r.pixel_cm, 2.0 * q.cell_width_mm / 10.0)
    t_min = max(2.0, 30.0 * r.frame_interval_s)
    if r.X_c_cm < x_min:
        return Check("early_transition", r.X_c_cm, x_min, False,
                     f"transition at X_c = {r.X_c_cm:.2f} cm, below {x_min:.2f} cm (20 px, 2 cell widths, 1 cm)")
    return Check("early_transition", r.t_c_s, t_min, r.t_c_s >= t_min,
                 f"transition at t_c = {r.t_c_s:.2f} s, before {t_min:.2f} s (2 s, 30 frames)")


def full_rate(q: QualityInputs, lo: float, hi: float) -> bool:
    """Whether the pipeline measured every frame over lo <= t <= hi: a check that
    reads frame-to-frame detail (the first change, the staircase's steps) only
    applies there; a pipeline that samples coarsely (`quick`) skips frames on purpose."""
    t = q.run.t[(q.run.t >= lo) & (q.run.t <= hi)]
    if t.size < 3 or not t[-1] > t[0]:
        return False
    gaps = np.diff(t)
    covered = float(np.sum(gaps[gaps <= 1.5 * q.run.frame_interval_s]))
    return covered >= 0.9 * float(t[-1] - t[0])  # at least 90 % of the span measured frame by frame


def t0_vs_first_change(q: QualityInputs) -> Check | None:
    """t0 (from the area line) against the first frame whose area rises above
    the run's own area noise, less the time the flux needs to fill that level."""
    r = q.run
    if not full_rate(q, -0.5, 0.5):
        return None
    fin = np.isfinite(r.area)
    t, A = r.t[fin], r.area[fin]
    pre = A[t < 0]
    px2 = 2.0 * r.pixel_cm ** 2
    if pre.size >= 5:
        base = float(np.median(pre[: max(5, pre.size // 2)]))
        # above the noise, and above what the area did before t0: a stream in view may flick a blob of
        # sand-grey in and out where it lands (its second differences mostly 0: no noise to see)
        level = base + max(5.0 * noise_sigma(pre), px2, 1.5 * float(np.max(np.abs(pre - base))))
    else:
        base, level = 0.0, px2
    above = A > level
    run3 = above[:-2] & above[1:-1] & above[2:] if above.size >= 3 else above
    idx = np.flatnonzero(run3)
    if idx.size == 0 or idx[0] == 0 or not _fin(r.F_in_cm2_s) or r.F_in_cm2_s <= 0:
        return None
    i = int(idx[0])
    # the crossing between frames i-1 and i, less the fill time of the level
    t_first = float(t[i - 1]) + 0.5 * float(t[i] - t[i - 1]) - (level - base) / r.F_in_cm2_s
    thr = max(3.0 * r.frame_interval_s, 0.1)
    return Check("t0_vs_first_change", abs(t_first), thr, abs(t_first) <= thr,
                 f"the area first rises above its noise at t = {t_first:+.2f} s, not at t0 (> {thr:.2f} s)")


def dropped_frames(q: QualityInputs) -> Check | None:
    """Gaps in the frame times beyond 1.5 nominal intervals, and repeated
    frames (identical area, X and theta while the heap grows)."""
    r = q.run
    if r.t.size < 3:
        return None
    nom = r.frame_interval_s
    gaps = np.diff(r.t)
    # a frame is missing where a stretch measured at full rate has a gap: its neighbouring
    # gaps are one interval (the pipeline's own skips, before t0 or between coarse samples,
    # are regular or long and have no full-rate neighbours)
    one = gaps <= 1.5 * nom
    inside = np.zeros(gaps.size, bool)
    if gaps.size >= 3:
        inside[1:-1] = one[:-2] & one[2:]
    big = (gaps > 1.5 * nom) & (gaps <= 6.5 * nom) & inside
    missing = int(np.sum(np.round(gaps[big] / nom) - 1))
    grow = r.t[1:] > 0
    same = np.ones(gaps.size, bool)
    for v in (r.area, r.X, r.theta):
        same &= np.isfinite(v[1:]) & (v[1:] == v[:-1])
    repeated = int(np.count_nonzero(same & grow))
    frac = (missing + repeated) / float(r.t.size + missing)
    return Check("dropped_frames", frac, 0.01, frac <= 0.01,
                 f"{missing} frames missing from the frame times and {repeated} repeated "
                 f"({100 * frac:.1f} % of the run, > 1 %)")


def expected_avalanches(q: QualityInputs) -> float:
    """Cycles mass conservation implies over the intermittent regime: a cycle
    of slope amplitude d(tan theta) takes tau = d(tan theta) X^2 / (2 F_in)."""
    r = q.run
    sd, _, n = sawtooth_sd(r)
    end = r.t_end_s if _fin(r.t_end_s) else float(r.t[-1])
    t, th, X = window(r, r.t_c_s, end, "theta", "X")
    if not _fin(sd, r.theta_s_deg, r.F_in_cm2_s) or t.size < 5:
        return float("nan")
    noise = noise_sigma(th)
    amp = SQRT12 * math.sqrt(max(sd * sd - noise * noise, 0.0))  # peak to peak of a sawtooth
    dtan = math.radians(amp) / math.cos(math.radians(r.theta_s_deg)) ** 2
    if dtan <= 0:
        return float("inf")
    rate = 2.0 * r.F_in_cm2_s / (dtan * np.maximum(X, 1e-6) ** 2)
    return float(np.sum(0.5 * (rate[1:] + rate[:-1]) * np.diff(t)))


def avalanche_count(q: QualityInputs) -> Check | None:
    r = q.run
    if not _fin(r.t_c_s):
        return None
    end = r.t_end_s if _fin(r.t_end_s) else float(r.t[-1])
    if end - r.t_c_s < MIN_REGIME_S or not full_rate(q, r.t_c_s, end):
        return None
    exp = expected_avalanches(q)
    if not _fin(exp) or exp < 3:
        return None
    obs = r.n_avalanches
    ratio = max(obs / exp, exp / obs) if obs > 0 else float("inf")
    return Check("avalanche_count", ratio, 3.0, ratio <= 3.0,
                 f"{obs} avalanches counted where the sawtooth and F_in imply {exp:.1f} (off by more than 3x)")


def calibration(q: QualityInputs) -> Check | None:
    """The calibration found in the image against the metadata, and the floor's straightness."""
    c = q.calibration
    if c is None:
        return None
    if c.get("used") == "mapping":  # the user's measured mapping: the image's lines were not used
        return Check("calibration", None, None, True, f"measured through {c['mapping']['source']}")
    if not c.get("found", True):
        return Check("calibration_not_found", None, None, False,
                     "the floor line and the closed wall were not found in the image")
    bad = []
    px, deg = c.get("disagreement_px"), c.get("disagreement_deg")
    bow, resid = c.get("bow_px"), c.get("residual_px")
    # a disagreement a second cue settles (the sand frame's wall, either way) is not a flag: the run was
    # measured with the corner the evidence gives (`calibration_choice`)
    if _fin(px) and px > DISAGREE_PX and c.get("unresolved", True):
        bad.append((px, DISAGREE_PX,
                    f"the corner found in the image is {px:.1f} px from the metadata's (> {DISAGREE_PX:g} px) and no "
                    f"second cue says which is right ({c.get('evidence', 'unconfirmed')}): measured with the "
                    f"{'image' if c.get('used') == 'image' else 'metadata'}'s wall"))
    if _fin(deg) and abs(deg) > DISAGREE_DEG:
        bad.append((abs(deg), DISAGREE_DEG,
                    f"the camera roll found differs from the metadata's by {abs(deg):.2f} deg (> {DISAGREE_DEG:g})"))
    if _fin(bow):
        thr = bow_limit_px(resid if _fin(resid) else 0.0)
        if bow > thr:
            bad.append((bow, thr, f"the floor line is bowed by {bow:.1f} px (> {thr:.1f} px: lens distortion?)"))
    if not bad:
        return Check("calibration", px if _fin(px) else None, DISAGREE_PX, True, "calibration consistent")
    v, thr, _ = bad[0]
    return Check("calibration", v, thr, False, "; ".join(m for *_, m in bad))


def scale(q: QualityInputs) -> Check | None:
    """The metadata's px_per_cm against a length the picture shows (`calibration_choice.scale_check`):
    every length and area of the run goes with it."""
    c = q.calibration
    sc = (c or {}).get("scale")
    if not sc or sc.get("status") == "unchecked":
        return None
    ln = max(sc["lengths"], key=lambda x: x["disagreement_rel"] / x["threshold_rel"])
    return Check("scale", ln["disagreement_rel"], ln["threshold_rel"], sc["status"] != "disagrees",
                 f"px_per_cm {sc['px_per_cm_given']:g} in the metadata, {ln['px_per_cm']:.3f} from the {ln['by']} "
                 f"({100 * ln['disagreement_rel']:.2f} % apart, > {100 * ln['threshold_rel']:.2f} %): lengths scale "
                 "with it, areas and F_in with its square")


def perspective(q: QualityInputs) -> Check | None:
    """Without a picture -> cell mapping, ruler ticks whose period changes across the picture: a camera not
    square to the glass, the scale not one number (`measure.perspective.perspective_check`)."""
    p = (q.calibration or {}).get("perspective")
    if not p:
        return None
    ok = p["status"] != "shows perspective"
    msg = (f"{p['by']} {p['period_near_px']:.2f} px apart near the wall, {p['period_far_px']:.2f} px far from it "
           f"({100 * p['change_rel']:.1f} % apart, > {100 * p['threshold_rel']:.1f} %): the camera is not square to "
           f"the glass and the scale changes across the picture; {HOW_TO_CALIBRATE}"
           if not ok else "the ruler's ticks are evenly spaced across the picture")
    return Check("perspective", p["change_rel"], p["threshold_rel"], ok, msg)


TARGETS = (("X_c_cm", "relative", 0.03), ("t_c_s", "t_c", 0.5), ("theta_s_deg", "absolute", 0.75),
           ("F_in_cm2_s", "relative", 0.02), ("h_cm", "absolute", 0.2))


def stderr_large(q: QualityInputs) -> Check | None:
    """A stderr beyond the lab's accuracy target: the number is imprecise to that accuracy. A note, not a
    flag: the stderr already says so, and a run is not likely wrong because it is imprecise."""
    worst, msgs = 0.0, []
    for key, kind, target in TARGETS:
        v, se = getattr(q.run, key), q.stderr(f"{key}_stderr")
        if not _fin(v, se):
            continue
        if kind == "relative":
            lim = target * abs(v)
        elif kind == "t_c":
            lim = max(target, 0.02 * abs(v))
        else:
            lim = target
        ratio = se / lim if lim > 0 else float("inf")
        worst = max(worst, ratio)
        if ratio > 1.0:
            msgs.append(f"{key} stderr {se:.3g} exceeds its target {lim:.3g}")
    return Check("stderr_large", worst, 1.0, not msgs, "; ".join(msgs) or "all stderrs within the targets",
                 severity="note")


CHECKS = (h_vs_feed, mass_balance, sqrt_law, early_transition, t0_vs_first_change, dropped_frames,
          avalanche_count, calibration, scale, perspective, stderr_large)
