"""The one runner of the studies: synthesise a scene, ingest it, process it and
compare the summary with the scene's truth; the study tables' error keys and
targets (`heaparchive.study.accuracy` under the names the study tables store), and
the rows and table of single scenes (spot checks, camera effects).
"""

from __future__ import annotations

import json
import shutil
import sys
import time
from collections.abc import Callable
from fractions import Fraction
from pathlib import Path
from typing import Any

from . import accuracy

__all__ = ["STUDY_KEYS", "ERROR_KEYS", "TARGETS", "run_case", "retime_with_pts", "scene_errors", "attempt",
           "checked_row", "format_spot_table", "write_outputs", "log_stderr"]

LogFn = Callable[[str], None]

#: `accuracy.errors` key -> the key the study tables store (signed errors)
STUDY_KEYS = {"X_c_rel": "X_c_rel_err", "t_c_s": "t_c_err_s", "theta_s_deg": "theta_s_err_deg",
              "F_in_rel": "F_in_rel_err"}
ERROR_KEYS = tuple(STUDY_KEYS.values())
#: `accuracy.TARGETS` of the study's quantities, under the study's keys (bounds on |error|)
TARGETS = {STUDY_KEYS[k]: accuracy.TARGETS[k] for k in STUDY_KEYS}


def log_stderr(msg: str) -> None:
    sys.stderr.write(msg + "\n")
    sys.stderr.flush()


# ------------------------------------------------------------------ one case
def retime_with_pts(video: Path, truth_path: Path, meta_path: Path, out_dir: Path) -> tuple[Path, Path]:
    """Re-mux a synthetic video into MKV whose packet timestamps are the true
    capture times (1 ms time base), and write a metadata copy without
    ``camera.fps`` (which would otherwise override the timestamps). Returns
    (video, metadata). The packets are copied, not re-encoded."""
    import av

    truth = json.loads(Path(truth_path).read_text())
    t0v = float(truth["params"]["t0_video_s"])
    t_cap = [t0v + float(t) for t in truth["series"]["t"]]
    out_dir.mkdir(parents=True, exist_ok=True)
    out_video = out_dir / (Path(video).stem + ".mkv")
    tb = Fraction(1, 1000)
    with av.open(str(video)) as src, av.open(str(out_video), "w", format="matroska") as dst:
        s_in = src.streams.video[0]
        s_out = dst.add_stream_from_template(s_in)
        s_out.time_base = tb
        i = 0
        for pkt in src.demux(s_in):
            if pkt.size == 0:
                continue
            if i >= len(t_cap):
                raise ValueError(f"retime: {video} has more packets than truth frames ({len(t_cap)})")
            pkt.stream = s_out
            pkt.time_base = tb
            pkt.pts = pkt.dts = int(round(t_cap[i] * 1000))
            pkt.duration = None
            dst.mux(pkt)
            i += 1
        if i != len(t_cap):
            raise ValueError(f"retime: {video} has {i} packets for {len(t_cap)} truth frames")
    meta = json.loads(Path(meta_path).read_text())
    meta.get("camera", {}).pop("fps", None)
    out_meta = out_dir / Path(meta_path).name
    out_meta.write_text(json.dumps(meta, indent=2))
    return out_video, out_meta


def rigsim_truth(summary: dict) -> dict:
    """A `heaparchive.rigsim` truth summary under the names of synth's (and the run summary's): h_cm is the
    measured mean h over the continuous regime (`h_meas_cm`), as `h_cm` of a run is; px_per_cm the true scale."""
    out = dict(summary)
    out["h_cm"] = summary.get("h_meas_cm") if summary.get("mode") == "fixed" else None
    out["t0_video_s"] = -float(summary["video_start_s"]) if summary.get("video_start_s") is not None else None
    return out


def run_case(params: dict, workdir: str | Path, *, pts: bool = False, stem: str = "run",
             spec: str = "standard", transform=None, generator: str = "synth") -> tuple[dict, dict]:
    """Generate one scene in `workdir`, ingest and process it; returns
    (found summary, truth summary, with the true `px_per_cm`). `generator`: "synth" (`heaparchive.synth`)
    or "rigsim" (`heaparchive.rigsim`, written apart from it; `params` are `make_run`'s, `seed` among them).
    With `pts` the video is first re-muxed with the true capture times (`retime_with_pts`, synth only);
    `transform(video, workdir)` returns another video made from the scene's (e.g. `camera_effects.apply_effect`)."""
    from heaparchive.operations.ingest import ingest
    from heaparchive.pipeline.process import process
    from heaparchive.pipeline.spec import load_spec

    d = Path(workdir)
    if generator == "rigsim":
        from heaparchive.rigsim import make_run

        paths = make_run(d / "scene", **params)
        truth = rigsim_truth(json.loads(Path(paths["truth"]).read_text())["summary"])
        video, meta, rig_log = Path(paths["video"]), Path(paths["meta"]), Path(paths["rig_log"])
    elif generator == "synth":
        from heaparchive.synth import generate

        res = generate(d / "scene", stem=stem, **params)
        doc = json.loads(res.truth.read_text())
        truth = {**doc["summary"], "px_per_cm": (doc.get("camera") or {}).get("px_per_cm")}
        video, meta, rig_log = res.video, res.meta, res.rig_log
        if pts:
            video, meta = retime_with_pts(res.video, res.truth, res.meta, d / "vfr")
    else:
        raise ValueError(f"unknown scene generator {generator!r} (synth or rigsim)")
    if transform is not None:
        video = transform(video, d)
    ing = ingest(d / "arch", video, meta, rig_log)
    [rep] = process(d / "arch", [ing.run_id], load_spec(spec), keep_going=False)
    return dict(rep.summary), truth


def scene_errors(found: dict | None, truth: dict | None, *, h: bool = False) -> dict:
    """The signed errors of `accuracy.errors` under the study's keys, and
    whether the regime is right (False without a result). With `h`, also
    ``h_err_cm``, |found - truth| of h (only when there is a result). An error
    is None when there is nothing to compare (no transition in the truth or
    in the result)."""
    if found is None:
        return {**{k: None for k in ERROR_KEYS}, "regime_ok": False}
    e = accuracy.errors(found, truth)
    row: dict[str, Any] = {STUDY_KEYS[k]: e[k] for k in STUDY_KEYS}
    row["regime_ok"] = accuracy.regime_ok(found, truth)
    if h:
        row["h_err_cm"] = None if e["h_cm"] is None else abs(e["h_cm"])
    return row


def attempt(run: Callable[[], tuple[dict, dict]], d: Path, *,
            keep: bool = False) -> tuple[dict | None, dict | None, str | None, float]:
    """(found, truth, error, wall seconds) of `run()`: `error` is None, or why
    the scene could not be analysed (a result, not a crash; found and truth
    are then None). The case's folder `d` is removed afterwards unless `keep`."""
    t = time.perf_counter()
    found = truth = error = None
    try:
        found, truth = run()
    except Exception as exc:
        error = f"{type(exc).__name__}: {exc}"
    finally:
        if not keep:
            shutil.rmtree(d, ignore_errors=True)
    return found, truth, error, time.perf_counter() - t


# ------------------------------------------------------------ single scenes
def checked_row(row: dict, d: Path, run, log: LogFn | None = None) -> dict:
    """`row` with the errors of `run(d)` -> (found summary, truth summary), the
    h error, `error` (None, or why the scene could not be analysed: a result,
    not a crash) and `wall_s`; `d` is removed afterwards."""
    found, truth, error, wall = attempt(lambda: run(d), d)
    row.update(scene_errors(found, truth, h=True))
    row["error"] = error
    row["wall_s"] = round(wall, 1)
    if log:
        log(f"{row['scene']}: {'failed: ' + row['error'] if row['error'] else 'done'} ({row['wall_s']} s)")
    return row


def _fmt(v, scale: float = 1.0, suffix: str = "", digits: int = 2) -> str:
    return "-" if v is None else f"{abs(v) * scale:.{digits}f}{suffix}"


def format_spot_table(rows: list[dict]) -> str:
    """The markdown table of docs/stress.md: |found - truth| per scene."""
    out = ["| scene (changes) | X_c | t_c s | theta_s ° | F_in | h cm | regime |", "|---|---|---|---|---|---|---|"]
    for r in rows:
        if r.get("error"):
            out.append(f"| {r['scene']} | failed: {r['error']} | | | | | |")
            continue
        out.append(f"| {r['scene']} | {_fmt(r.get('X_c_rel_err'), 100, ' %')} | {_fmt(r.get('t_c_err_s'))} | "
                   f"{_fmt(r.get('theta_s_err_deg'))} | {_fmt(r.get('F_in_rel_err'), 100, ' %')} | "
                   f"{_fmt(r.get('h_err_cm'))} | {'right' if r.get('regime_ok') else 'wrong'} |")
    return "\n".join(out)


def write_outputs(out: Path, name: str, doc: dict, table: str, *, table_ext: str, allow_nan: bool = True) -> None:
    """``OUT/NAME.json`` (the document, indent 1) and ``OUT/NAME.TABLE_EXT`` (the table)."""
    (out / f"{name}.json").write_text(json.dumps(doc, indent=1, allow_nan=allow_nan) + "\n")
    (out / f"{name}.{table_ext}").write_text(table + "\n")
