"""`heaparchive events` on a processed synthetic video, against the generator's
truth (truth.json "events" and its kinematics); the catalog in show, the
exports and the plots; refusals leave the archive as it was."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest
import xarray as xr
from typer.testing import CliRunner

from heaparchive._cli.app import app
from heaparchive.analysis.events import EVENT_FIELDS
from heaparchive.archive.repo import Archive
from heaparchive.synth import generate
from heaparchive.synth.scene import SceneParams
from heaparchive.synth.truth import build_model
from helpers import one_error_line
from test_end_to_end import cli  # the CLI call that must succeed, shared with the end-to-end tests

runner = CliRunner()
SCENE = dict(mode="fixed", F_cm2_s=2.0, h_cm=1.0, seed=1, width_px=320, height_px=240, fps=20, codec="mjpeg",
             duration_s=15.0)


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    d = tmp_path_factory.mktemp("events")
    res = generate(d / "scene", stem="f1", **SCENE)
    arch = d / "arch"
    cli("ingest", d / "scene", "--archive", arch)
    cli("process", "--all", "--archive", arch)
    rid = json.loads(cli("runs", "--json", "--archive", arch))[0]["run_id"]
    truth = json.loads(res.truth.read_text())
    return d, arch, rid, truth


def _theil_sen(t, u):
    i, j = np.triu_indices(t.size, 1)
    return float(np.median((u[j] - u[i]) / (t[j] - t[i])))


def test_events_json_against_the_truth(run):
    d, arch, rid, truth = run
    out = json.loads(cli("events", rid, "--json", "--archive", arch))
    assert out["run_id"] == rid and list(out) == ["run_id", "events"]
    ev = out["events"]
    assert all(list(e) == list(EVENT_FIELDS) for e in ev)
    t_last = truth["series"]["t"][-1]
    avs = [a for a in truth["events"]["avalanches"] if a["t_start"] < t_last]
    assert len(ev) == len(avs) >= 5
    ts = [e["t_s"] for e in ev]
    assert ts == sorted(ts)
    model = build_model(SceneParams(**truth["params"]))
    t_frames = np.asarray(truth["series"]["t"])
    prev_end = truth["summary"]["t_c_s"]
    for k, (e, a) in enumerate(zip(ev, avs)):
        assert abs(e["t_s"] - a["t_start"]) <= 0.1, k  # two frames at 20 fps
        assert e["partial"] in (False, None)
        if e["dX_cm"] is not None:
            assert e["dX_cm"] == pytest.approx(a["X_after"] - a["X_before"], abs=0.1), k
        if e["plateau_s"] is not None:
            assert e["plateau_s"] == pytest.approx(a["t_start"] - prev_end, abs=0.15), k
        if e["plateau_mass_s"] is not None and e["plateau_s"] is not None and e["plateau_s"] > 0.5:
            assert 0.75 < e["plateau_s"] / e["plateau_mass_s"] < 1.3, k  # the generator conserves mass
        if e["avalanche_s"] is not None:
            assert 0.5 * (a["t_end"] - a["t_start"]) <= e["avalanche_s"] <= a["t_end"] - a["t_start"] + 0.1, k
        if e["avalanche_speed_cm_s"] is not None:
            assert e["avalanche_speed_cm_s"] == pytest.approx(a["X_after"] / (a["t_end"] - a["t_start"]), rel=0.5)
        plateau = (t_frames > prev_end) & (t_frames < a["t_start"])
        if e["front_speed_cm_s"] is not None and np.count_nonzero(plateau) >= 8:
            u = model.kin.state(t_frames[plateau]).u
            assert e["front_speed_cm_s"] == pytest.approx(-_theil_sen(t_frames[plateau], u), rel=0.35), k
        prev_end = a["t_end"]
    assert sum(e["front_speed_cm_s"] is not None for e in ev) >= len(ev) - 1
    assert sum(e["avalanche_speed_cm_s"] is not None for e in ev) >= len(ev) // 2


def test_table_and_show_summary(run):
    d, arch, rid, truth = run
    ev = json.loads(cli("events", rid, "--json", "--archive", arch))["events"]
    lines = cli("events", rid, "--archive", arch).splitlines()
    assert lines[0] == f"run {rid}: {len(ev)} avalanche(s)" and len(lines) == 3 + len(ev)
    assert "plateau_mass" in lines[1] and "front_cm_s" in lines[1]
    s = json.loads(cli("show", rid, "--json", "--archive", arch))["summary"]["events"]
    assert s["n"] == len(ev) and s["n_partial"] == 0
    dX = [e["dX_cm"] for e in ev if e["dX_cm"] is not None]
    assert s["dX_cm"]["mean"] == pytest.approx(np.mean(dX)) and s["dX_cm"]["n"] == len(dX)


def test_refusals_leave_the_archive_as_it_was(run, tmp_path):
    d, arch, rid, truth = run
    head = Archive.open(arch).head()
    one_error_line(runner.invoke(app, ["events", "no-such-run", "--archive", str(arch)]), "no-such-run")
    one_error_line(runner.invoke(app, ["events", rid, "--at", "no-such-tag", "--archive", str(arch)]), "no-such-tag")
    one_error_line(runner.invoke(app, ["plot", rid, "--kind", "spacetime", "-o", str(tmp_path / "x.gif"),
                                       "--archive", str(arch)]), ".png")
    assert Archive.open(arch).head() == head


def test_exports_carry_the_catalog(run, tmp_path):
    d, arch, rid, truth = run
    ev = json.loads(cli("events", rid, "--json", "--archive", arch))["events"]
    cli("export", tmp_path / "nc", "--format", "netcdf", "--archive", arch)
    ds = xr.open_dataset(tmp_path / "nc" / "runs" / f"{rid}.nc")
    assert ds.sizes["event"] == len(ev)
    np.testing.assert_allclose(ds["t_s"].values, [e["t_s"] for e in ev])
    assert ds["front_speed_cm_s"].attrs["units"] == "cm s-1" and "flag_meanings" in ds["partial"].attrs
    ds.close()
    cli("export", tmp_path / "csv", "--format", "csv", "--archive", arch)
    with open(tmp_path / "csv" / "runs" / f"{rid}_events.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == len(ev) and list(rows[0]) == list(EVENT_FIELDS)
    assert [float(r["t_s"]) for r in rows] == [e["t_s"] for e in ev]
    assert [r["partial"] for r in rows] == ["" if e["partial"] is None else str(int(e["partial"])) for e in ev]


def test_plot_kinds_events_and_spacetime(run, tmp_path):
    d, arch, rid, truth = run
    for kind in ("events", "spacetime"):
        target = tmp_path / f"{kind}.png"
        args = ["plot", "--kind", kind, "-o", target, "--archive", arch]
        cli(*(args if kind == "events" else [args[0], rid, *args[1:]]))
        assert target.stat().st_size > 10_000
