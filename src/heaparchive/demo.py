"""`make demo`: the main job end to end on synthetic data.

synth (fixed-h runs at three drop heights, one filmed by a camera rolled by
1.5 deg, and a variable-h run, known answers) → ingest → process → compare →
export, then a table of what the pipeline found, with its stderr, next to the
truth, and each run's calibration and self-checks. Usage: python -m heaparchive.demo OUTDIR
"""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
import time
from pathlib import Path

SCENES = [
    # stem, synth options
    ("fixed-h1.0", ["--mode", "fixed", "--F", "2.0", "--h", "1.0", "--seed", "1", "--codec", "mjpeg"]),
    ("fixed-h2.0", ["--mode", "fixed", "--F", "2.0", "--h", "2.0", "--seed", "2", "--codec", "mpeg4",
                    "--polarity", "dark", "--roll-deg", "1.5"]),
    ("fixed-h4.0", ["--mode", "fixed", "--F", "2.0", "--h", "4.0", "--seed", "3", "--codec", "ffv1"]),
    ("variable-h0_12", ["--mode", "variable", "--F", "2.0", "--h0", "12.0", "--seed", "4", "--codec", "mjpeg"]),
]


def _cli(*args: str, capture: bool = True) -> str:
    cmd = [sys.executable, "-m", "heaparchive", *args]
    res = subprocess.run(cmd, capture_output=capture, text=True)
    if res.returncode != 0:
        sys.stderr.write((res.stderr or "") + (res.stdout or ""))
        raise SystemExit(f"demo step failed: heaparchive {' '.join(args)}")
    return res.stdout


def main(out: str = "demo-out") -> None:
    outdir = Path(out).absolute()
    if outdir.exists():
        print(f"replacing {outdir} (the previous demo's output)")
        shutil.rmtree(outdir)
    (outdir / "scenes").mkdir(parents=True)
    archive = str(outdir / "archive")
    t_start = time.perf_counter()
    print(f"heaparchive demo in {outdir}\n")
    print("1. synth: four synthetic runs with known answers")
    for stem, opts in SCENES:
        _cli("synth", str(outdir / "scenes"), "--stem", stem, *opts)
        print(f"   {stem}")
    print("2. ingest: batch ingest of the folder (video + metadata + rig log by file stem)")
    print("   " + _cli("ingest", str(outdir / "scenes"), "--archive", archive).strip().replace("\n", "\n   "))
    print("3. process: the standard pipeline on every run, two workers")
    print("   " + _cli("process", "--all", "--workers", "2", "--archive", archive).strip().replace("\n", "\n   "))
    print("4. compare: fixed-h runs predict the variable-h run")
    print(_cli("compare", "--archive", archive, "--plot", str(outdir / "compare.png")))
    print("5. export: a NetCDF bundle for collaborators")
    _cli("export", str(outdir / "bundle"), "--archive", archive)
    _cli("verify", str(outdir / "bundle"))
    print(f"   {outdir / 'bundle'} (verified)\n")
    rows = json.loads(_cli("runs", "--json", "--archive", archive))
    print("What the pipeline found, next to the truth:")
    hdr = f"{'run':<16} {'quantity':<12} {'measured':>10} {'stderr':>8} {'truth':>10} {'error':>10}"
    print(hdr + "\n" + "-" * len(hdr))
    by_stem = {}
    for stem, _ in SCENES:
        truth = json.loads((outdir / "scenes" / f"{stem}.truth.json").read_text())["summary"]
        meta = json.loads((outdir / "scenes" / f"{stem}.json").read_text())
        by_stem[meta["run_id"]] = (stem, truth)
    checks = []
    for row in rows:
        stem, truth = by_stem[row["run_id"]]
        shown = json.loads(_cli("show", row["run_id"], "--json", "--archive", archive))
        for key, label in (("X_c_cm", "X_c cm"), ("t_c_s", "t_c s"), ("theta_s_deg", "theta_s deg"),
                           ("F_in_cm2_s", "F_in cm2/s"), ("h_cm", "h cm")):
            m, t, se = shown.get(key), truth.get(key), shown.get(f"{key}_stderr")
            if m is None and t is None:
                continue
            err = f"{m - t:+10.3f}" if (m is not None and t is not None) else f"{'-':>10}"
            se_s = f"{se:>8.3f}" if se is not None else f"{'-':>8}"
            print(f"{stem:<16} {label:<12} {m if m is not None else float('nan'):>10.3f} {se_s} "
                  f"{t if t is not None else float('nan'):>10.3f} {err}")
        cal, q = shown.get("calibration") or {}, shown.get("quality") or {}
        flags = ", ".join(f["name"] for f in q.get("flags", [])) or "no flag raised"
        checks.append(f"{stem:<16} roll {cal.get('roll_deg', float('nan')):+.2f} deg "
                      f"({'resampled' if cal.get('rectified') else 'level: own pixels'}), "
                      f"quality {q.get('status')}: {flags}")
    print("\nCalibration found in each run's first frames, and its self-checks:")
    print("\n".join(checks))
    print(f"\ndone in {time.perf_counter() - t_start:.0f} s; archive at {archive}; plot at {outdir / 'compare.png'}")


if __name__ == "__main__":
    main(*(sys.argv[1:2] or ["demo-out"]))
