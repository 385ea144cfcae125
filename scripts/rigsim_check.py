"""Generate a varied set of rigsim runs and measure each with the project's CLI, as
/work/shared/tools/footage_check.py does (ingest --json, process, show --json), printing its errors against
the generator's truth.

Run from the project's root:  .venv/bin/python scripts/rigsim_check.py [--n 12] [--keep DIR] [--json OUT]
One line per run (the run's setting, errors, regime, quality status and flags) and a last line with the count
within the targets (FINE for px_per_cm >= 20, COARSE below: footage_check's table).  h is compared for fixed
runs only (the project reports h_cm for fixed runs; a variable run's h0 comes from its metadata).
"""
import argparse
import json
import math
import os
import shutil
import subprocess
import sys
import tempfile
import time

import numpy as np

FINE = {"X_c": 0.01, "t_c": 0.2, "theta": 0.3, "F": 0.005, "h": 0.1}
COARSE = {"X_c": 0.03, "t_c": 0.5, "theta": 0.75, "F": 0.02, "h": 0.2}

# the set spans 12-40 px/cm, both polarities and walls, stream 0.2-1 cm and 2-8 px, lead 1 s / negative
# lead / flow starting late, fixed and variable feeds, distractors and camera errors on some
VARIANTS = [
    dict(px_per_cm=12.5, polarity="front", closed_wall="left", stream_offset_cm=0.35, stream_width_px=3,
         mode="fixed"),
    dict(px_per_cm=16.0, polarity="back", closed_wall="right", stream_offset_cm=0.2, stream_width_px=2,
         mode="fixed", lead_s=-2.0),
    dict(px_per_cm=20.5, polarity="front", closed_wall="right", stream_offset_cm=0.6, stream_width_px=5,
         mode="variable", lead_s=2.0, late_flow=True),
    dict(px_per_cm=24.0, polarity="back", closed_wall="left", stream_offset_cm=1.0, stream_width_px=8,
         mode="fixed", ticks="floor", dust=True),
    dict(px_per_cm=28.0, polarity="front", closed_wall="left", stream_offset_cm=0.35, stream_width_px=4,
         mode="variable", ticks="wall"),
    dict(px_per_cm=33.0, polarity="back", closed_wall="right", stream_offset_cm=0.5, stream_width_px=6,
         mode="fixed", dust=True, roll_deg=0.5),
    dict(px_per_cm=40.0, polarity="front", closed_wall="right", stream_offset_cm=0.8, stream_width_px=7,
         mode="fixed"),
    dict(px_per_cm=14.0, polarity="back", closed_wall="left", stream_offset_cm=0.45, stream_width_px=2,
         mode="variable", lead_s=-1.5),
    dict(px_per_cm=18.0, polarity="front", closed_wall="left", stream_offset_cm=0.25, stream_width_px=6,
         mode="fixed", corner_error_px=[2, -1]),
    dict(px_per_cm=22.0, polarity="back", closed_wall="left", stream_offset_cm=0.7, stream_width_px=3,
         mode="fixed", lead_s=1.5, late_flow=True),
    dict(px_per_cm=30.0, polarity="front", closed_wall="right", stream_offset_cm=0.35, stream_width_px=5,
         mode="variable", ticks="floor"),
    dict(px_per_cm=36.6, polarity="back", closed_wall="left", stream_offset_cm=0.9, stream_width_px=4,
         mode="fixed", meta_px_per_cm=36.0, dust=True),
]


def params_for(seed):
    """The variant of this seed, with a flux and feed height that put t_c at 8-20 s (bounded run length)."""
    v = dict(VARIANTS[seed % len(VARIANTS)])
    rng = np.random.default_rng([seed, 77])
    tc = rng.uniform(8.0, 20.0)
    if v["mode"] == "fixed":
        F = float(np.round(rng.uniform(1.0, 2.5), 3))
        v.update(F_in=F, h_cm=float(np.round(np.clip(tc / (3.6 * F), 1.5, 8.0), 2)))
    else:
        F = float(np.round(rng.uniform(1.0, 1.8), 3))
        v.update(F_in=F, h0_cm=float(np.round(rng.uniform(6.0, 10.0), 2)))
    return v


def run(ha, *args):
    p = subprocess.run([ha, *args], capture_output=True, text=True, timeout=1800)
    return p.returncode, p.stdout, p.stderr


def errors(s, tr):
    num = lambda k: s.get(k) if isinstance(s.get(k), (int, float)) else math.nan
    if tr["X_c_cm"] is None:  # no transition in the truth: only the regime can be right
        return {"regime": 0.0 if s.get("regime") == "continuous" else math.inf}
    e = {"X_c": abs(num("X_c_cm") - tr["X_c_cm"]) / tr["X_c_cm"],
         "t_c": abs(num("t_c_s") - tr["t_c_s"]),
         "theta": abs(num("theta_s_deg") - tr["theta_s_deg"]),
         "F": abs(num("F_in_cm2_s") - tr["F_in_cm2_s"]) / tr["F_in_cm2_s"]}
    if tr.get("mode") == "fixed" and tr.get("h_meas_cm") is not None:
        e["h"] = abs(num("h_cm") - tr["h_meas_cm"])
    return {k: (math.inf if v != v else v) for k, v in e.items()}


def describe(p, tr):
    lead = "late-flow" if p.get("late_flow") else ("neg-lead" if p.get("lead_s", 1.0) < 0 else "lead")
    extra = [k for k in ("ticks", "dust", "roll_deg", "corner_error_px", "meta_px_per_cm") if k in p]
    return (f"{tr['px_per_cm']:.1f}px/cm {p['polarity']}-lit wall-{p['closed_wall']} {p['mode']} "
            f"stream {p['stream_offset_cm']}cm/{p['stream_width_px']}px {lead}"
            + (" +" + ",".join(extra) if extra else ""))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, default=12)
    ap.add_argument("--keep", metavar="DIR", help="keep the runs (and the archive) in DIR")
    ap.add_argument("--json", metavar="OUT", help="write the per-run errors to OUT")
    ap.add_argument("--heaparchive", default=os.path.join(".venv", "bin", "heaparchive"))
    a = ap.parse_args()
    ha = a.heaparchive
    if not os.path.exists(ha):
        print(f"no {ha}: run make env first")
        return 1
    sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "src"))
    from heaparchive.rigsim import make_run

    root = os.path.abspath(a.keep) if a.keep else tempfile.mkdtemp(prefix="rigsim-check-")
    os.makedirs(root, exist_ok=True)
    arch = os.path.join(root, "archive")
    ids, info = {}, {}
    for seed in range(a.n):
        p = params_for(seed)
        d = os.path.join(root, f"run{seed:02d}")
        t = time.time()
        paths = make_run(d, seed=seed, **p)
        gen_s = time.time() - t
        tr = json.load(open(paths["truth"]))["summary"]
        info[seed] = (p, tr, gen_s)
        rc, out, err = run(ha, "ingest", paths["video"], "--meta", paths["meta"], "--rig-log", paths["rig_log"],
                           "--archive", arch, "--json")
        if rc != 0:
            print(f"seed {seed}: ingest failed: {(err.strip().splitlines() or ['?'])[-1][:160]}", flush=True)
            continue
        ids[seed] = json.loads(out)["run_id"]
    failed = {}
    if ids:
        rc, out, err = run(ha, "process", *ids.values(), "--archive", arch)
        for line in (out + "\n" + err).splitlines():  # "RUN_ID: FAILED: reason"
            rid, sep, rest = line.partition(": FAILED: ")
            if sep:
                failed[rid.strip()] = rest.strip()
    good, dump = 0, []
    for seed, rid in ids.items():
        p, tr, gen_s = info[seed]
        rc, out, err = run(ha, "show", rid, "--archive", arch, "--json")
        if rc != 0:
            print(f"seed {seed}: show failed: {(err.strip().splitlines() or ['?'])[-1][:160]}")
            continue
        s = json.loads(out)
        tol = FINE if tr["px_per_cm"] >= 20 else COARSE
        e = errors(s, tr)
        off = [k for k, v in e.items() if v > tol.get(k, 0.0)]
        q = s.get("quality") or {}
        flags = ",".join(f.get("name", "?") for f in q.get("flags", [])) or "-"
        good += not off
        print(f"seed {seed:2d} [{describe(p, tr)}] truth X_c {tr['X_c_cm'] or float('nan'):.2f} t_c "
              f"{tr['t_c_s'] or float('nan'):.2f}: " + " ".join(f"{k} {v:.3g}" for k, v in e.items())
              + f" | {'within targets' if not off else 'off: ' + '/'.join(off)} | regime {s.get('regime')}"
              + f" | quality {q.get('status')} {flags}"
              + (f" | process failed: {failed[rid][:120]}" if rid in failed else ""), flush=True)
        dump.append({"seed": seed, "run_id": rid, "params": p, "truth": {k: tr[k] for k in (
            "X_c_cm", "t_c_s", "theta_s_deg", "F_in_cm2_s", "h_meas_cm", "px_per_cm", "regime")},
            "measured": {k: s.get(k) for k in ("X_c_cm", "t_c_s", "theta_s_deg", "F_in_cm2_s", "h_cm", "regime")},
            "errors": {k: (None if v == math.inf else v) for k, v in e.items()}, "off": off,
            "quality": q.get("status"), "flags": flags.split(","), "process_failed": failed.get(rid),
            "generate_s": gen_s})
    print(f"rigsim runs: {good}/{a.n} within the targets")
    if a.json:
        with open(a.json, "w") as f:
            json.dump(dump, f, indent=1)
    if not a.keep:
        shutil.rmtree(root, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
