"""Exported values equal the archive's, for every format, read back by the readers collaborators use."""

from __future__ import annotations

import csv
import json

import h5py
import numpy as np
import pandas as pd
import pytest
import xarray as xr

from export_helpers import MATERIAL, STDERR_KEYS, SUMMARY_A, SUMMARY_B, exported_stderr, exported_surface, read_series
from heaparchive.definitions import SUMMARY_VARS

SERIES = ("t", "area", "X", "theta", "apex", "h")
NUMBERS = [k for k in SUMMARY_VARS if k != "regime"]
QUALITY = {"tiny-run": ("suspect", "h_vs_feed early_transition"), "frames-run": ("unknown", "")}


def _num(v):
    return np.nan if v is None else float(v)


def _eq(a, b):
    np.testing.assert_array_equal(np.asarray(a), np.asarray(b))  # NaN == NaN here, values bit-equal


def _check_run_dataset(ds: xr.Dataset, env, run_id: str, summary: dict, spacetime: bool):
    want = read_series(env["archive"], run_id)
    for name in SERIES:
        _eq(ds[name].values, want[name])
        assert ds[name].dtype == want[name].dtype
        assert ds[name].attrs["units"] and ds[name].attrs["long_name"]
    assert ds["t"].attrs["units"] == "s" and ds["theta"].attrs["units"] == "degree"
    for name in NUMBERS:
        got = ds[name].values.item()
        _eq(got, _num(summary.get(name)))
    for key in STDERR_KEYS:
        _eq(ds[f"{key}_stderr"].values.item(), _num(exported_stderr(summary, key)))
        assert ds[f"{key}_stderr"].attrs["units"] == (SUMMARY_VARS[key][0] or "1")
        assert ds[key].attrs["ancillary_variables"] == f"{key}_stderr"
    assert (ds.attrs["quality"], ds.attrs["quality_flags"]) == QUALITY[run_id]
    assert ds.attrs["run_id"] == run_id and ds.attrs["regime"] == summary["regime"]
    assert ds.attrs["Conventions"] == "CF-1.10"
    prov = json.loads(ds.attrs["provenance_json"])
    assert prov["pipeline"] == "standard" and ds.attrs["pipeline_sha256"] == prov["pipeline_sha256"]
    assert json.loads(ds.attrs["summary_json"])["regime"] == summary["regime"]
    if spacetime:
        m = read_series(env["archive"], run_id, "measure")
        _eq(ds["surface"].values, exported_surface(m))
        assert np.isnan(ds["surface"].values).any() and (m["surface"] == 0).any()
        assert ds["surface"].dtype == np.float32 and ds["surface"].dims == ("t_video", "xpos")
        _eq(ds["wall_line"].values, m["wall_line"])
        assert ds["wall_line"].dtype == np.uint8 and ds["wall_line"].dims == ("t_video", "ypos")
        _eq(ds["t_video"].values, m["t_video_s"])
        _eq(ds["xpos"].values, m["x"])
        _eq(ds["ypos"].values, m["y"])
    else:
        assert "surface" not in ds and "wall_line" not in ds


def test_netcdf_xarray(bundles, archive_env):
    out = bundles["netcdf"].outdir
    with xr.open_dataset(out / "runs" / "tiny-run.nc") as ds:
        _check_run_dataset(ds, archive_env, "tiny-run", SUMMARY_A, spacetime=True)
        assert json.loads(ds.attrs["metadata_json"]) == archive_env["meta"]
        assert ds.attrs["metadata_camera_px_per_cm"] == 10.0 and ds.attrs["institution"] == "Test Lab"
    with xr.open_dataset(out / "runs" / "frames-run.nc") as ds:
        _check_run_dataset(ds, archive_env, "frames-run", SUMMARY_B, spacetime=False)
        assert np.isnan(ds["n_avalanches"].values)  # missing count: _FillValue -1 decodes to NaN


def test_netcdf_h5py(bundles, archive_env):
    """What a reader without the netCDF library sees: plain HDF5 datasets, NaN where missing."""
    out = bundles["netcdf"].outdir
    want = read_series(archive_env["archive"], "tiny-run")
    m = read_series(archive_env["archive"], "tiny-run", "measure")
    with h5py.File(out / "runs" / "tiny-run.nc", "r") as f:
        for name in SERIES:
            _eq(f[name][...], want[name])
        _eq(f["surface"][...], exported_surface(m))
        _eq(f["wall_line"][...], m["wall_line"])
        assert f["X_c_cm"][()] == SUMMARY_A["X_c_cm"] and np.isnan(f["t_open_s"][()])
        assert f["n_avalanches"][()] == 12
        units = f["area"].attrs["units"]
        assert (units.decode() if isinstance(units, bytes) else units) == "cm2"
        assert f.attrs["run_id"] in ("tiny-run", b"tiny-run")
    with h5py.File(out / "summary.nc", "r") as f:
        ids = [b"".join(row).decode() for row in f["run_id"][...]]  # NC_CHAR: a char array per run
        assert ids == ["frames-run", "tiny-run"]
        assert list(f["n_avalanches"][...]) == [-1, 12]


def test_netcdf_summary(bundles):
    with xr.open_dataset(bundles["netcdf"].outdir / "summary.nc") as ds:
        assert list(ds["run_id"].values) == ["frames-run", "tiny-run"]
        for i, s in enumerate((SUMMARY_B, SUMMARY_A)):
            for name in NUMBERS:
                _eq(ds[name].values[i], _num(s.get(name)))
            for key in STDERR_KEYS:
                _eq(ds[f"{key}_stderr"].values[i], _num(exported_stderr(s, key)))
            assert ds["regime"].values[i] == s["regime"] and ds["mode"].values[i] == s["mode"]
        assert ds["F_in_cm2_s"].attrs["units"] == "cm2 s-1" and ds["F_in_cm2_s_stderr"].attrs["units"] == "cm2 s-1"
        assert [tuple(ds[k].values[i] for k in ("quality", "quality_flags")) for i in range(2)] == \
            [QUALITY["frames-run"], QUALITY["tiny-run"]]


def test_zarr(bundles, archive_env):
    out = bundles["zarr"].outdir
    with xr.open_zarr(out / "runs" / "tiny-run.zarr") as ds:
        _check_run_dataset(ds.load(), archive_env, "tiny-run", SUMMARY_A, spacetime=True)
    with xr.open_zarr(out / "runs" / "frames-run.zarr") as ds:
        _check_run_dataset(ds.load(), archive_env, "frames-run", SUMMARY_B, spacetime=False)
    with xr.open_zarr(out / "summary.zarr") as ds:
        assert list(ds["run_id"].values) == ["frames-run", "tiny-run"]
        _eq(ds["X_c_min_cm"].values, [SUMMARY_B["X_c_min_cm"], np.nan])


def test_csv(bundles, archive_env):
    out = bundles["csv"].outdir
    for run_id, summary in (("tiny-run", SUMMARY_A), ("frames-run", SUMMARY_B)):
        want = read_series(archive_env["archive"], run_id)
        with open(out / "runs" / f"{run_id}.csv", newline="") as fh:
            rows = list(csv.reader(fh))
        assert rows[0] == list(SERIES)
        cols = list(zip(*rows[1:]))
        for i, name in enumerate(SERIES):
            _eq([float(v) if v else np.nan for v in cols[i]], want[name])  # exact: shortest repr round-trips
        df = pd.read_csv(out / "runs" / f"{run_id}.csv")
        for name in SERIES:
            _eq(df[name].to_numpy(), want[name])
        side = json.loads((out / "runs" / f"{run_id}.json").read_text())
        assert side["columns"]["area"] == {"units": "cm2", "long_name": "side-view area of the heap"}
        assert side["summary"]["regime"] == summary["regime"] and side["provenance"]["pipeline"] == "standard"
    s = pd.read_csv(out / "summary.csv")
    assert list(s["run_id"]) == ["frames-run", "tiny-run"]
    for i, summ in enumerate((SUMMARY_B, SUMMARY_A)):
        for name in NUMBERS:
            _eq(s[name].to_numpy(dtype=float)[i], _num(summ.get(name)))
        for key in STDERR_KEYS:
            _eq(s[f"{key}_stderr"].to_numpy(dtype=float)[i], _num(exported_stderr(summ, key)))
        assert s["regime"][i] == summ["regime"]
    assert list(s["quality"]) == ["unknown", "suspect"]
    assert list(s["quality_flags"].fillna("")) == ["", "h_vs_feed early_transition"]
    assert list(s["material"]) == ["test sand", MATERIAL]  # CSV keeps UTF-8
    assert not (out / "runs" / "tiny-run.nc").exists()


@pytest.mark.parametrize("fmt", ["netcdf", "csv", "zarr"])
def test_unprocessed_run_skipped_with_note(bundles, fmt):
    m = json.loads((bundles[fmt].outdir / "manifest.json").read_text())
    assert [r["run_id"] for r in m["runs"]] == ["frames-run", "tiny-run"]
    assert m["skipped"] == [{"run_id": "raw-only", "reason": "not processed yet"}]
    assert "raw-only: not processed yet" in (bundles[fmt].outdir / "README.txt").read_text()
