"""The main job through the CLI on small synthetic runs: contract keys, plots,
export of really processed runs, and parallel results identical to sequential."""

from __future__ import annotations

import json

import numpy as np
import pytest
from typer.testing import CliRunner

from heaparchive._cli.app import app
from heaparchive.archive import layout
from heaparchive.archive.repo import Archive
from heaparchive.synth import generate

runner = CliRunner()
SMALL = dict(width_px=320, height_px=240, fps=20, codec="mjpeg")
SCENES = {
    "f1": dict(mode="fixed", F_cm2_s=2.0, h_cm=1.0, seed=1),
    "f2": dict(mode="fixed", F_cm2_s=2.0, h_cm=2.0, seed=2, polarity="dark"),
    "f4": dict(mode="fixed", F_cm2_s=2.0, h_cm=4.0, seed=3),
    "v12": dict(mode="variable", F_cm2_s=2.0, h0_cm=12.0, seed=4),
}


def cli(*args):
    res = runner.invoke(app, [str(a) for a in args])
    assert res.exit_code == 0, res.output
    return res.stdout


@pytest.fixture(scope="module")
def processed(tmp_path_factory):
    d = tmp_path_factory.mktemp("e2e")
    for stem, p in SCENES.items():
        generate(d / "scenes", stem=stem, **SMALL, **p)
    arch = d / "arch"
    out = json.loads(cli("ingest", d / "scenes", "--archive", arch, "--json"))
    assert [r["status"] for r in out["runs"]] == ["ingested"] * 4
    rep = json.loads(cli("process", "--all", "--workers", "2", "--archive", arch, "--json"))
    assert rep["failed"] == [] and len(rep["runs"]) == 4
    return d, arch


def test_show_json_contract_keys(processed):
    d, arch = processed
    rows = json.loads(cli("runs", "--json", "--archive", arch))
    assert len(rows) == 4
    for key in ("run_id", "mode", "F_in_cm2_s", "h_cm", "h0_cm", "X_c_cm", "t_c_s", "theta_s_deg", "regime", "processed"):
        assert all(key in r for r in rows), key
    assert all(r["processed"] for r in rows)
    fixed = [r for r in rows if r["mode"] == "fixed"][0]
    s = json.loads(cli("show", fixed["run_id"], "--json", "--archive", arch))
    for key in ("run_id", "mode", "F_in_cm2_s", "h_cm", "h0_cm", "X_c_cm", "t_c_s", "theta_s_deg", "regime",
                "n_avalanches", "t0_video_s"):
        assert key in s, key
    p = s["provenance"]
    assert set(p) >= {"pipeline", "pipeline_sha256", "code_version", "input_sha256", "snapshot"}
    assert p["pipeline"] == "standard" and len(p["pipeline_sha256"]) == 64 and len(p["input_sha256"]) == 64
    assert p["snapshot"] == Archive.open(arch).head()


def test_products_have_units_and_long_names(processed):
    d, arch = processed
    root = Archive.open(arch).read().root
    rid = layout.run_ids(root)[0]
    for grp in ("measure", "series"):
        g = root[f"runs/{rid}/products/{grp}"]
        for name in g.array_keys():
            a = g[name]
            assert "units" in a.attrs and "long_name" in a.attrs, (grp, name)
    m = root[f"runs/{rid}/products/measure"]
    assert m["surface"].shape[1] == m["x"].shape[0] and m["wall_line"].shape[1] == m["y"].shape[0]


def test_compare_json_contract(processed):
    d, arch = processed
    out = json.loads(cli("compare", "--json", "--archive", arch, "--plot", d / "fig5.png"))
    g = out["groups"][0]
    assert {"F_in_cm2_s", "fixed_runs", "P_s_cm1_5", "P_stderr"} <= set(g)
    assert len(g["fixed_runs"]) == 3
    [pred] = out["predictions"]
    assert {"run_id", "h0_cm", "F_in_cm2_s", "X_c_pred_cm", "X_c_meas_cm", "t_c_pred_s", "t_c_meas_s"} <= set(pred)
    # fixed-h runs predict the variable-h run (synthetic runs made with one P)
    assert pred["X_c_pred_cm"] == pytest.approx(pred["X_c_meas_cm"], rel=0.05)
    assert pred["t_c_pred_s"] == pytest.approx(pred["t_c_meas_s"], rel=0.10)
    assert (d / "fig5.png").stat().st_size > 10_000


@pytest.mark.parametrize("kind", ["series", "spacetime"])
def test_run_plots_render(processed, kind):
    d, arch = processed
    rid = json.loads(cli("runs", "--json", "--archive", arch))[0]["run_id"]
    target = d / f"{kind}.png"
    cli("plot", rid, "--kind", kind, "-o", target, "--archive", arch)
    import matplotlib.image as mpimg

    img = mpimg.imread(target)
    assert img.ndim == 3 and img.shape[0] > 200 and img[..., :3].std() > 0.05


def test_scaling_plot_renders(processed):
    d, arch = processed
    cli("plot", "--kind", "scaling", "-o", d / "scaling.pdf", "--archive", arch)
    assert (d / "scaling.pdf").read_bytes()[:4] == b"%PDF"


def test_export_processed_runs_and_verify(processed):
    d, arch = processed
    cli("export", d / "bundle", "--archive", arch)
    cli("verify", d / "bundle")
    import xarray as xr

    root = Archive.open(arch).read().root
    rid = layout.run_ids(root)[0]
    nc = sorted((d / "bundle" / "runs").glob(f"{rid}*.nc"))[0]
    with xr.open_dataset(nc) as ds:
        np.testing.assert_array_equal(ds["X"].values, root[f"runs/{rid}/products/series/X"][:])


def test_parallel_equals_sequential(processed):
    d, arch = processed
    root = Archive.open(arch).read().root
    rid = layout.run_ids(root)[0]
    before = {k: np.asarray(root[f"runs/{rid}/products/measure/{k}"][:])
              for k in root[f"runs/{rid}/products/measure"].array_keys()}
    cli("process", rid, "--force", "--workers", "1", "--archive", arch)
    root = Archive.open(arch).read().root
    for k, v in before.items():
        np.testing.assert_array_equal(v, root[f"runs/{rid}/products/measure/{k}"][:], err_msg=k)


def test_process_needs_runs(processed):
    d, arch = processed
    res = runner.invoke(app, ["process", "--archive", str(arch)])
    assert res.exit_code == 2
    res = runner.invoke(app, ["process", "nosuch", "--archive", str(arch)])
    assert res.exit_code == 1 and "no run" in res.stderr
