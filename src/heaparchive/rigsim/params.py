"""Every setting of one run, drawn from its seed unless given: one place that says what can vary and how much.

Separate random streams (physics, scene, frames) so that changing, say, the codec or the picture size does not
change the heap that was drawn for a seed.
"""
from __future__ import annotations

import numpy as np

CELL_LENGTH_CM = 28.0
CELL_WIDTH_MM = 12.0
SIZES = [(480, 360), (512, 384), (640, 480), (800, 600), (1024, 768), (1280, 720)]
DEFAULTS = dict(
    px_per_cm=None, width=None, height=None, fps=None, codec="h264", crf=None, preset="ultrafast",
    closed_wall=None, polarity=None, F_in=None, mode=None, h_cm=None, h0_cm=None, X_c=None, prefactor=None,
    theta_s=None, lead_s=1.0, stream_start_s=0.0, late_flow=False, duration_s=None, until_open=False,
    after_open_s=3.0, stream_offset_cm=None, stream_width_px=None, stream_density=None, hopper=None,
    wall_contrast=None, ticks=None, dust=None, uneven_light=None, flicker=None, noise_sigma=None,
    flowing_layer=True, roll_deg=0.0, corner_error_px=(0, 0), meta_px_per_cm=None, run_id=None,
    date="2026-03-14",
)


def streams(seed):
    """Independent generators for the physics, the static scene and the per-frame randomness."""
    ss = np.random.SeedSequence([int(seed), 0x5A4D])
    return [np.random.default_rng(s) for s in ss.spawn(4)]


def draw(seed, **given):
    """A complete parameter dict for `seed`; keys in `given` win.  Unknown keys are refused."""
    bad = set(given) - set(DEFAULTS)
    if bad:
        raise TypeError(f"unknown rigsim parameters: {sorted(bad)}")
    p = dict(DEFAULTS)
    p.update({k: v for k, v in given.items() if v is not None or k in ("run_id",)})
    p["seed"] = int(seed)
    rp, rs, _rf, rc = streams(seed)
    # draws happen in a fixed order whatever is given, so one override does not shift the others
    d = dict(
        px_per_cm=float(np.round(rc.uniform(12, 40), 2)), fps=int(rc.choice([25, 30, 30, 50])),
        crf=int(rc.integers(18, 27)), closed_wall=str(rc.choice(["left", "right"])),
        polarity=str(rc.choice(["front", "back"])),
        F_in=float(np.round(rp.uniform(0.8, 3.0), 3)), mode=str(rp.choice(["fixed", "fixed", "variable"])),
        h_cm=float(np.round(rp.uniform(1.5, 6.0), 2)), h0_cm=float(np.round(rp.uniform(8.0, 14.0), 2)),
        prefactor=float(3.3 * rp.uniform(0.88, 1.12)), theta_s=float(rp.uniform(31.0, 35.0)),
        stream_offset_cm=float(np.round(rs.uniform(0.2, 1.0), 3)), stream_width_px=int(rs.integers(2, 9)),
        stream_density=float(rs.uniform(0.55, 0.9)), hopper=str(rs.choice(["funnel", "box"])),
        wall_contrast=str(rs.choice(["bright", "dark"])), ticks=str(rs.choice(["none", "none", "floor", "wall"])),
        dust=bool(rs.random() < 0.35), uneven_light=float(rs.uniform(0.0, 0.25)),
        flicker=float(rs.uniform(0.0, 0.02)), noise_sigma=float(rs.uniform(1.0, 3.5)),
    )
    for k, v in d.items():
        if p.get(k) is None:
            p[k] = v
    if p["mode"] == "fixed":
        p["h0_cm"] = None
    else:
        p["h_cm"] = None
    if p["width"] is None or p["height"] is None:
        p["width"], p["height"] = pick_size(p["px_per_cm"], p, rc)
    if p["meta_px_per_cm"] is None:
        p["meta_px_per_cm"] = p["px_per_cm"]
    p["corner_error_px"] = tuple(int(v) for v in p["corner_error_px"])
    check(p)
    return p


def pick_size(ppc, p, rng):
    """The smallest listed picture (or the next one, by the seed) that holds the whole cell and the hopper."""
    need_w = CELL_LENGTH_CM * ppc + 2.0 * ppc + 16
    ok = [s for s in SIZES if s[0] >= need_w]
    if not ok:
        w = int(np.ceil(need_w / 16.0) * 16)
        return w, int(np.ceil(w * 0.5625 / 16) * 16)
    i = min(int(rng.integers(0, 2)), len(ok) - 1)
    return ok[i]


def check(p):
    if p["closed_wall"] not in ("left", "right"):
        raise ValueError("closed_wall: 'left' or 'right'")
    if p["polarity"] not in ("front", "back"):
        raise ValueError("polarity: 'front' (sand brighter) or 'back' (sand darker)")
    if p["mode"] not in ("fixed", "variable"):
        raise ValueError("mode: 'fixed' or 'variable'")
    if p["codec"] not in ("h264", "mjpeg", "ffv1"):
        raise ValueError("codec: 'h264', 'mjpeg' or 'ffv1'")
    if not 0.0 < p["stream_offset_cm"] < 3.0:
        raise ValueError("stream_offset_cm: expected 0 < d < 3 cm")
    if p["F_in"] <= 0:
        raise ValueError("F_in: expected > 0")
    if p["fps"] <= 0 or p["px_per_cm"] <= 0:
        raise ValueError("fps and px_per_cm: expected > 0")
