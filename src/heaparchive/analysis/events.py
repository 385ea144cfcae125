"""The event catalog of the intermittent regime: one entry per sawtooth cycle
(plateau, then avalanche), in time order (pure numpy).

Input: the frames from the transition t_c to the end of the analysis (t in s
since the first grains), their X, theta, and optionally the surface field
(frame, x) in cm. Method (docs/definitions.md, "Avalanches and fronts"):

1. Avalanches are the drops of the mean slope: a zigzag over theta (median of
   `smooth_frames`) with a reversal threshold D = max(drop_sigmas * sigma_theta,
   drop_min_deg), sigma_theta the run's theta noise (second differences). Each
   peak is an avalanche start `t_s` (theta_before = the raw maximum there), the
   next trough its theta_after.
2. The X levels before and after are medians of X over the plateau before and
   the plateau after; dX is their difference. An avalanche whose dX is below
   max(step_sigmas * sigma_X, px / 2) does not reach the toe: `partial`.
3. On the surface field, the frame-to-frame change dh (box-smoothed over
   `box_px` columns) locates the uphill front during a plateau (the column of
   the largest deposit, above front_sigmas noise sigmas of dh) and the
   avalanche's head (the column of the strongest erosion). Their speeds are the
   Theil-Sen slopes through the tracked positions (at least `min_track_frames`
   frames). The avalanche lasts from t_s to the last frame
   that erodes; without the field, for a full avalanche, to the time X
   reaches its new level.
4. Plateau k starts at t_c (k = 0) or where avalanche k-1 ended; its
   mass-conservation duration is tau = (tan theta_before - tan theta_start) X^2 /
   (2 F_in) (`model.t_c_triangular_s`), theta_start the slope at the plateau
   start (the minimum since the previous avalanche when that start is unknown).
   A fall of theta with no rise before it, no X step and no erosion is no
   avalanche (a step front entering the slope's fit window dips the slope).

Values that cannot be measured are None (never a made-up number).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from heaparchive._tables import check_numbers
from heaparchive.analysis.model import t_c_triangular_s
from heaparchive.analysis.series_fit import median_smooth, noise_sigma
from heaparchive.errors import InputError

__all__ = ["EventParams", "EventInputs", "EVENT_FIELDS", "find_events", "event_columns", "events_from_columns",
           "event_stats"]

#: The contract's fields of one event, in order (CONTRACT.md, `events --json`).
EVENT_FIELDS = ("t_s", "plateau_start_s", "plateau_s", "plateau_mass_s", "dX_cm", "theta_before_deg",
                "theta_after_deg", "front_speed_cm_s", "avalanche_s", "avalanche_speed_cm_s", "partial")


@dataclass(frozen=True)
class EventParams:
    """Thresholds of `find_events`, in units of the run's own noise where they can be."""

    smooth_frames: int = 3
    drop_sigmas: float = 6.0
    drop_min_deg: float = 0.3
    step_sigmas: float = 4.0
    front_sigmas: float = 4.0
    box_px: int = 3
    min_track_frames: int = 3
    gap_factor: float = 2.5

    def __post_init__(self) -> None:
        check_numbers(self, "events", positive=True)


@dataclass(frozen=True)
class EventInputs:
    """The frames of the intermittent regime (t in s since the first grains) and
    the run's numbers the thresholds and tau need."""

    t: np.ndarray
    X: np.ndarray
    theta: np.ndarray
    t_c: float
    F_in: float
    X_sigma: float
    px_cm: float
    surface: np.ndarray | None = None  # (frame, x) cm, same frames as t
    x: np.ndarray | None = None        # cm from the closed wall

    def __post_init__(self) -> None:
        n = np.asarray(self.t).size
        for name in ("X", "theta"):
            if np.asarray(getattr(self, name)).shape != (n,):
                raise InputError(f"events: {name} must have one value per frame ({n}), got "
                                 f"{np.asarray(getattr(self, name)).shape}")
        if self.surface is not None:
            if self.x is None or np.shape(self.surface) != (n, np.asarray(self.x).size):
                raise InputError(f"events: surface must be (frame, x) = ({n}, len(x)), got {np.shape(self.surface)}")


# ------------------------------------------------------------------ helpers
def _none(v) -> float | None:
    return float(v) if v is not None and np.isfinite(v) else None


@dataclass(frozen=True)
class _Swing:
    """A fall of the zigzag: its peak and trough frames; `final` when y rose again
    by the threshold after the trough (else the data ended in the fall); `rose`
    when y had risen by the threshold before the peak (a sawtooth tooth)."""

    peak: int
    trough: int
    final: bool
    rose: bool


def _swings(y: np.ndarray, drop: float) -> list[_Swing]:
    """The falls of a zigzag over y with reversal threshold `drop`, in order."""
    fin = np.flatnonzero(np.isfinite(y))
    out: list[_Swing] = []
    if fin.size < 3:
        return out
    up, i_hi, i_lo = True, int(fin[0]), int(fin[0])
    base = low = float(y[fin[0]])  # base: the lowest value before the current peak
    for i in fin[1:]:
        if up:
            if y[i] >= y[i_hi]:
                i_hi, base = int(i), low
            elif y[i_hi] - y[i] >= drop:
                up, i_lo = False, int(i)
            low = min(low, float(y[i]))
        else:
            if y[i] <= y[i_lo]:
                i_lo = int(i)
            elif y[i] - y[i_lo] >= drop:
                out.append(_Swing(i_hi, i_lo, True, bool(y[i_hi] - base >= drop)))
                up, i_hi, base, low = True, int(i), float(y[i_lo]), float(y[i_lo])
    if not up:
        out.append(_Swing(i_hi, i_lo, i_lo != int(fin[-1]), bool(y[i_hi] - base >= drop)))
    return out


def _drop_start(y: np.ndarray, ip: int, iq: int, tol: float) -> int:
    """The last frame before the fall from the peak ip: a flat top (the front
    above the slope's fit window) ends where y first falls `tol` below the peak."""
    i = ip
    while i + 1 < iq and np.isfinite(y[i + 1]) and y[i + 1] >= y[ip] - tol:
        i += 1
    return i


def _extreme(y: np.ndarray, i: int, half: int, largest: bool) -> int:
    """Index of the raw maximum (or minimum) of y within `half` frames of i."""
    lo, hi = max(0, i - half), min(y.size, i + half + 1)
    w = y[lo:hi]
    if largest:
        return lo + int(np.argmax(np.nan_to_num(w, nan=-np.inf)))
    return lo + int(np.argmin(np.nan_to_num(w, nan=np.inf)))


def _full_rate_end(t: np.ndarray, factor: float) -> int:
    """Frames [0, end) up to the first gap of more than `factor` frame intervals
    (a coarse pass after a full-rate window cannot resolve the cycles)."""
    if t.size < 2:
        return t.size
    dt = np.diff(t)
    fine = float(np.percentile(dt, 10))
    gaps = np.flatnonzero(dt > factor * fine)
    return int(gaps[0]) + 1 if gaps.size else t.size


#: surface rows read at a time by the event catalog's field (a lazy surface is read block by block)
FIELD_BLOCK = 512


def _read(S, a: int, b: int) -> np.ndarray:
    """Rows a..b-1 of the surface S (an array, or anything with `read_block`) as a C float array."""
    block = S.read_block(a, b) if hasattr(S, "read_block") else S[a:b]
    block = np.asarray(block)
    return np.ascontiguousarray(block, dtype=block.dtype if block.dtype in (np.float32, np.float64) else np.float64)


@dataclass(frozen=True)
class _Field:
    """Frame-to-frame surface change of the stretch's surface `S`: row i is the change from frame
    i-1 to i (row 0 zero), box-smoothed along x, 0 outside the heap (`rows`); `thr` = front_sigmas
    noise sigmas. Rows are worked out when asked for (`analysis._field`), from a surface that may
    itself be read block by block (`pipeline.spill.RowWindow`), so a long run's field is never
    held whole."""

    S: object  # (n, nx): an array, or rows read with `read_block`
    X: np.ndarray  # float64 (n,): the toe of each frame
    x: np.ndarray
    box: int
    thr: float

    @property
    def n(self) -> int:
        return int(self.S.shape[0])

    def rows(self, a: int, b: int) -> np.ndarray:
        """Rows a..b-1 of the field, float64 (the numbers the whole field would hold there)."""
        from heaparchive.analysis._field import change_field

        a, b = max(0, int(a)), min(self.n, int(b))
        if b <= a:
            return np.zeros((0, self.S.shape[1]))
        a0 = max(a - 1, 0)  # row a's change needs frame a-1
        out = np.empty((b - a0, self.S.shape[1]), np.float64)
        change_field(_read(self.S, a0, b), self.X[a0:b], self.x, self.box, out, np.empty(0), False)
        return out[a - a0:]


def _noise_values(S, X: np.ndarray, x: np.ndarray, box: int) -> np.ndarray:
    """The field's values inside the heap, rows 1.. in row order, the surface read FIELD_BLOCK rows at a
    time (each block from the row before it, whose values the block before collected)."""
    from heaparchive.analysis._field import change_field

    n, nx = S.shape
    v = np.empty(n * nx, np.float64)  # only the part written is touched
    scratch = np.empty((1, nx), np.float64)
    k = 0
    for a in range(0, n, FIELD_BLOCK):
        a0 = max(a - 1, 0)
        b = min(n, a + FIELD_BLOCK)
        k += change_field(_read(S, a0, b), X[a0:b], x, box, scratch, v[k:], True)
    return v[:k]


def _field(inp: EventInputs, end: int, p: EventParams) -> _Field | None:
    if inp.surface is None or end < 3:
        return None
    S = inp.surface[:end]
    X = np.ascontiguousarray(inp.X[:end], dtype=np.float64)
    x = np.ascontiguousarray(inp.x, dtype=np.float64)
    v = _noise_values(S, X, x, int(p.box_px))
    if v.size < 10:
        return None
    med = float(np.median(v, overwrite_input=True))  # v is our own buffer: reordered, then overwritten
    np.abs(np.subtract(v, med, out=v), out=v)
    sigma = 1.4826 * float(np.median(v, overwrite_input=True))
    if not sigma > 0:
        return None
    return _Field(S, X, x, int(p.box_px), p.front_sigmas * sigma)


def _theil_sen(t: np.ndarray, pos: np.ndarray, p: EventParams) -> float | None:
    """Median of the pairwise slopes (cm/s) of the tracked positions: up to ~29 %
    of wrong positions (the jet's landing place at the wall, where sand
    arrives in most frames) do not move it. None below min_track_frames."""
    ok = np.isfinite(pos)
    if np.count_nonzero(ok) < p.min_track_frames:
        return None
    tt, xx = t[ok], pos[ok]
    i, j = np.triu_indices(tt.size, 1)
    dt = tt[j] - tt[i]
    good = dt > 0
    return _none(np.median((xx[j] - xx[i])[good] / dt[good])) if np.any(good) else None


def _uphill_front(f: _Field, t: np.ndarray, i0: int, i1: int, X: float, p: EventParams) -> float | None:
    """Speed (cm/s, positive uphill) of the deposit front over frames (i0, i1]:
    the column of the largest deposit on the heap in each frame where it is
    above threshold, and the Theil-Sen slope through those positions."""
    if f is None or not np.isfinite(X) or i1 - i0 < p.min_track_frames:
        return None
    rows = f.rows(i0 + 1, i1 + 1)
    cols = f.x < X
    if not np.any(cols):
        return None
    k = np.argmax(np.where(cols, rows, -np.inf), axis=1)
    big = rows[np.arange(rows.shape[0]), k] > f.thr
    v = _theil_sen(t[i0 + 1:i1 + 1], np.where(big, f.x[k], np.nan), p)
    return -v if v is not None else None


def _avalanche_track(f: _Field, t: np.ndarray, i_s: int, stop: int, p: EventParams
                     ) -> tuple[int | None, float | None]:
    """(Last eroding frame, head speed cm/s downhill) of the avalanche starting at
    frame i_s. The head is the column of the strongest erosion; it is searched
    downhill of the previous frame's head (less two boxes), the first frame
    needing front_sigmas noise sigmas and the next half that (hysteresis: the
    head fades as it stops). The first frame may come one frame late."""
    if f is None:
        return None, None
    last, pos, lo_x = None, [], -np.inf
    margin = 2 * int(p.box_px) * float(np.median(np.diff(f.x))) if f.x.size > 1 else 0.0
    end = min(stop, f.n)
    dh = f.rows(i_s + 1, end)
    for i in range(i_s + 1, end):
        row = np.where(f.x >= lo_x, dh[i - i_s - 1], np.inf)
        k = int(np.argmin(row))
        if -row[k] <= (f.thr if last is None else 0.5 * f.thr):
            if last is None and i <= i_s + 1:
                continue
            break
        last = i
        pos.append(f.x[k])
        lo_x = f.x[k] - margin
    if last is None:
        return None, None
    first = last - len(pos) + 1
    return last, _theil_sen(t[first:last + 1], np.asarray(pos, float), p)


def _crossing(t: np.ndarray, y: np.ndarray, i0: int, i1: int, level: float) -> float | None:
    """First time in frames [i0, i1) at which y reaches `level` from below,
    linearly interpolated between frames."""
    for i in range(max(i0, 1), i1):
        if np.isfinite(y[i]) and y[i] >= level:
            if np.isfinite(y[i - 1]) and y[i - 1] < level and i > i0:
                return float(t[i - 1] + (level - y[i - 1]) / (y[i] - y[i - 1]) * (t[i] - t[i - 1]))
            return float(t[i])
    return None


def _median(y: np.ndarray, i0: int, i1: int) -> float | None:
    w = y[max(i0, 0):max(i1, 0)]
    w = w[np.isfinite(w)]
    return float(np.median(w)) if w.size else None


def _tau_mass(X: float | None, lo: float | None, hi: float | None, F: float) -> float | None:
    if X is None or lo is None or hi is None or not (F > 0) or not (0 < lo < 90 and 0 < hi < 90):
        return None
    return _none(t_c_triangular_s(X, hi, F) - t_c_triangular_s(X, lo, F))


@dataclass(frozen=True)
class _Run:
    """The frames being catalogued and the thresholds derived from them."""

    t: np.ndarray
    X: np.ndarray
    theta: np.ndarray
    field: _Field | None
    thr_x: float
    F_in: float
    theta_sigma: float
    p: EventParams


def _avalanche(r: _Run, ip: int, stop: int, x_after: float | None, partial: bool | None
               ) -> tuple[float | None, float | None, bool]:
    """(End time, head speed, eroded) of the avalanche starting at frame ip: the
    last eroding frame on the surface field, else (full avalanches) when X
    reaches its new level."""
    last, speed = _avalanche_track(r.field, r.t, ip, stop, r.p)
    if last is not None:
        return float(r.t[last]), speed, True
    if partial is False and x_after is not None:
        return _crossing(r.t, r.X, ip, stop, x_after - r.thr_x), None, False
    return None, None, False


def _plateau_start_theta(r: _Run, i_ps: int | None, prev_trough: int, ip: int) -> float | None:
    """The slope where the plateau starts (median-smoothed), for tau: a step front
    entering the slope's fit window lowers the mean slope for a while after, so
    the minimum would overstate the rise. Unknown start: the minimum since the last trough."""
    if i_ps is not None and i_ps < r.t.size:
        lo = max(0, i_ps - r.p.smooth_frames // 2)
        return _none(np.nanmedian(r.theta[lo:i_ps + r.p.smooth_frames // 2 + 1]))
    low = r.theta[prev_trough:ip + 1]
    return _none(np.nanmin(low)) if np.any(np.isfinite(low)) else None


def _event(r: _Run, swing: _Swing, prev_trough: int, next_peak: int,
           plateau_start: float | None) -> tuple[dict | None, float | None]:
    """One catalog entry (contract fields) and the time its avalanche ended. None
    for a fall that is no avalanche: no rise before it, no X step, no erosion
    (the slope dips as a step front enters its fit window)."""
    half = r.p.smooth_frames // 2
    i_max = _extreme(r.theta, swing.peak, half, True)
    iq = _extreme(r.theta, swing.trough, half, False)
    ip = _drop_start(r.theta, i_max, iq, 3.0 * r.theta_sigma)
    final = swing.final
    th_before = _none(r.theta[i_max])
    th_after = _none(r.theta[iq]) if final else None
    x_before = _median(r.X, prev_trough, ip + 1)
    x_after = _median(r.X, iq, next_peak + 1) if final else None
    dX = x_after - x_before if x_before is not None and x_after is not None else None
    partial = bool(dX < r.thr_x) if dX is not None else None
    i_ps = int(np.searchsorted(r.t, plateau_start)) if plateau_start is not None else None
    th_low = _plateau_start_theta(r, i_ps, prev_trough, ip)
    t_end, av_speed, eroded = _avalanche(r, ip, next_peak, x_after, partial)
    if not (swing.rose or eroded or partial is False):
        return None, plateau_start
    t_s = float(r.t[ip])
    front = _uphill_front(r.field, r.t, i_ps, ip, x_before if x_before is not None else np.nan, r.p) \
        if i_ps is not None else None
    ev = {
        "t_s": t_s,
        "plateau_start_s": _none(plateau_start) if plateau_start is not None else None,
        "plateau_s": _none(t_s - plateau_start) if plateau_start is not None else None,
        "plateau_mass_s": _tau_mass(x_before, th_low, th_before, r.F_in),
        "dX_cm": _none(dX) if dX is not None else None,
        "theta_before_deg": th_before,
        "theta_after_deg": th_after,
        "front_speed_cm_s": front,
        "avalanche_s": _none(t_end - t_s) if t_end is not None else None,
        "avalanche_speed_cm_s": av_speed,
        "partial": partial,
    }
    return ev, t_end


def _run(inp: EventInputs, p: EventParams) -> _Run | None:
    """The full-rate frames from t_c on, and the run's thresholds (None: too few frames)."""
    t = np.asarray(inp.t, dtype=float)
    if not np.isfinite(inp.t_c) or t.size < 5:
        return None
    i0 = int(np.searchsorted(t, inp.t_c))
    end = i0 + _full_rate_end(t[i0:], p.gap_factor)
    if end - i0 < 5:
        return None
    sub = EventInputs(t[i0:end], np.asarray(inp.X, float)[i0:end], np.asarray(inp.theta, float)[i0:end],
                      inp.t_c, inp.F_in, inp.X_sigma, inp.px_cm,
                      None if inp.surface is None else inp.surface[i0:end], inp.x)
    sigma_x = inp.X_sigma if np.isfinite(inp.X_sigma) else noise_sigma(sub.X)
    thr_x = max(p.step_sigmas * sigma_x, 0.5 * inp.px_cm)
    return _Run(sub.t, sub.X, sub.theta, _field(sub, end - i0, p), thr_x, float(inp.F_in), noise_sigma(sub.theta), p)


def find_events(inp: EventInputs, params: EventParams | None = None) -> list[dict]:
    """The catalog of the intermittent regime, one dict per avalanche in time
    order (the contract's fields; see the module doc). Empty when no transition."""
    p = params or EventParams()
    r = _run(inp, p)
    if r is None:
        return []
    ths = median_smooth(r.theta, p.smooth_frames)
    drop = max(p.drop_sigmas * r.theta_sigma, p.drop_min_deg)
    swings = _swings(ths, drop)
    out: list[dict] = []
    start: float | None = float(inp.t_c)
    prev_trough = 0
    for k, sw in enumerate(swings):
        next_peak = swings[k + 1].peak if k + 1 < len(swings) else r.t.size - 1
        ev, t_end = _event(r, sw, prev_trough, next_peak, start)
        if ev is not None:
            out.append(ev)
        start, prev_trough = t_end, sw.trough
    return out


# ------------------------------------------------------------------ storage and statistics
def event_columns(events: list[dict]) -> dict[str, np.ndarray]:
    """One 1-D array per field on the event dimension: floats with NaN for
    None; `partial` as int8 (1 partial, 0 reaches the toe, -1 unknown)."""
    cols = {f: np.array([np.nan if e[f] is None else float(e[f]) for e in events], dtype=np.float64)
            for f in EVENT_FIELDS if f != "partial"}
    cols["partial"] = np.array([-1 if e["partial"] is None else int(bool(e["partial"])) for e in events], np.int8)
    return {f: cols[f] for f in EVENT_FIELDS}


def events_from_columns(cols: dict) -> list[dict]:
    """Inverse of `event_columns` (NaN and -1 back to None)."""
    n = len(np.asarray(cols["t_s"]))
    out = []
    for i in range(n):
        e = {f: _none(float(np.asarray(cols[f])[i])) for f in EVENT_FIELDS if f != "partial"}
        flag = int(np.asarray(cols["partial"])[i])
        e["partial"] = None if flag < 0 else bool(flag)
        out.append({f: e[f] for f in EVENT_FIELDS})
    return out


def _spread(vals: list) -> dict:
    v = np.array([x for x in vals if x is not None and np.isfinite(x)], dtype=float)
    return {"n": int(v.size), "mean": _none(v.mean()) if v.size else None,
            "sd": _none(v.std(ddof=1)) if v.size > 1 else None}


def event_stats(events: list[dict]) -> dict:
    """Counts, means and standard deviations (spread over the events, ddof 1) of
    the catalog: the `events` block of a run's summary."""
    def ratio(e):
        a, b = e["plateau_s"], e["plateau_mass_s"]
        return a / b if a is not None and b is not None and b > 0 else None

    def dtheta(e):
        a, b = e["theta_before_deg"], e["theta_after_deg"]
        return a - b if a is not None and b is not None else None

    return {
        "n": len(events),
        "n_partial": sum(1 for e in events if e["partial"] is True),
        "dX_cm": _spread([e["dX_cm"] for e in events if e["partial"] is False]),
        "dtheta_deg": _spread([dtheta(e) for e in events]),
        "plateau_s": _spread([e["plateau_s"] for e in events]),
        "plateau_ratio": _spread([ratio(e) for e in events]),
        "front_speed_cm_s": _spread([e["front_speed_cm_s"] for e in events]),
        "avalanche_s": _spread([e["avalanche_s"] for e in events]),
        "avalanche_speed_cm_s": _spread([e["avalanche_speed_cm_s"] for e in events]),
    }
