"""The read side of the API: open_archive, the catalog, a run's summary, series, space-time
field and events, compare, history, a tagged version; and that nothing large is read early."""

from __future__ import annotations

import json
import math
import subprocess
import sys

import numpy as np
import pandas as pd
import pytest
import xarray as xr
import zarr

import heaparchive as ha
from heaparchive.archive.query import catalog, run_events, run_products, show_run
from heaparchive.archive.repo import Archive as Repository


def test_import_is_cheap_and_names_resolve():
    """`import heaparchive` loads none of numpy, pandas, xarray, zarr; every name of __all__ is there."""
    code = ("import sys, heaparchive as ha\n"
            "heavy = [m for m in ('numpy', 'pandas', 'xarray', 'zarr', 'icechunk', 'dask') if m in sys.modules]\n"
            "assert not heavy, heavy\n"
            "print(sorted(ha.__all__))")
    out = subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, text=True).stdout
    assert "open_archive" in out
    for name in ha.__all__:
        assert getattr(ha, name) is not None
    with pytest.raises(AttributeError):
        ha.no_such_name  # noqa: B018


def test_open_refusals(tmp_path):
    with pytest.raises(ha.NotFoundError, match="no archive at"):
        ha.open_archive(tmp_path / "nothing-here")
    assert not (tmp_path / "nothing-here").exists()
    with pytest.raises(ha.InputError, match="mode must be 'r' or 'w'"):
        ha.open_archive(tmp_path, mode="a")
    with pytest.raises(ha.InputError, match="reads a fixed version"):
        ha.open_archive(tmp_path, at="v1", mode="w")


def test_runs_is_the_catalog(api_archive):
    arch = ha.open_archive(api_archive)
    df = arch.runs()
    rows = catalog(Repository.open(api_archive).read().root)
    assert isinstance(df, pd.DataFrame) and list(df.index) == [r["run_id"] for r in rows]
    for r in rows:
        for k in ("mode", "X_c_cm", "t_c_s", "quality"):
            v = df.loc[r["run_id"], k]
            assert v == r[k] or (r[k] is None and pd.isna(v))
    assert df.attrs["units"]["X_c_cm"] == "cm" and df.attrs["units"]["X_c_cm_stderr"] == "cm"
    assert df.attrs["snapshot"] == arch.snapshot
    fixed = arch.runs(where='mode == "fixed"')
    assert list(fixed.index) == ["fixed-a", "fixed-b"]
    with pytest.raises(ha.InputError, match="--where"):
        arch.runs(where="mode ==")


def test_run_summary_is_show_json(api_archive):
    arch = ha.open_archive(api_archive)
    run = arch.run("fixed-a")
    assert run.summary == show_run(Repository.open(api_archive).read(), "fixed-a")
    assert run.processed and run.quality["status"] == "ok"
    with pytest.raises(ha.NotFoundError, match="no run 'nope' in the archive"):
        arch.run("nope")


def _count_reads(monkeypatch) -> list[str]:
    """Record the path of every Zarr array whose data is read."""
    seen: list[str] = []
    orig = zarr.Array.__getitem__

    def getitem(self, sel):
        seen.append(self.path)
        return orig(self, sel)

    monkeypatch.setattr(zarr.Array, "__getitem__", getitem)
    return seen


def test_opening_a_run_reads_no_large_array(api_archive, monkeypatch):
    """Opening, the summary, series() and spacetime() read only coordinates; the data when used."""
    seen = _count_reads(monkeypatch)
    run = ha.open_archive(api_archive).run("fixed-b")
    ds = run.series()
    field = run.spacetime()
    data_paths = [p for p in seen if p.split("/")[-1] in ("X", "theta", "area", "apex", "h", "surface")]
    assert data_paths == [], data_paths
    assert isinstance(ds["X"].data, __import__("dask.array", fromlist=["Array"]).Array)
    assert field.dims == ("t", "x") and field.shape[1] > 0
    float(ds["X"].max())  # used: read now
    assert any(p.endswith("products/series/X") for p in seen)
    assert not any(p.endswith("measure/surface") for p in seen)
    field.values
    assert any(p.endswith("measure/surface") for p in seen)


def test_series_and_spacetime_match_the_products(api_archive):
    """The same numbers as the archive's products, with units and long names."""
    arch = ha.open_archive(api_archive)
    run = arch.run("variable-c")
    ds = run.series().load()
    ref = run_products(Repository.open(api_archive).read(), "variable-c")
    for k in ("X", "theta", "area", "apex", "h"):
        np.testing.assert_array_equal(ds[k].values, ref["series"][k].values)
    np.testing.assert_array_equal(ds.t.values, ref["series"].t.values)
    assert ds["X"].attrs["units"] == "cm" and ds["theta"].attrs["units"] == "degree"
    assert ds["X"].attrs["long_name"] == "base length from the closed wall to the toe"
    assert ds.attrs["run_id"] == "variable-c" and ds.attrs["quality"] == "ok"
    assert math.isclose(ds.attrs["X_c_cm"], run.summary["X_c_cm"])
    s = run.spacetime()
    np.testing.assert_array_equal(s.values, ref["surface"].values)
    np.testing.assert_array_equal(s.t.values, ref["surface"].t.values)
    assert s.dims == ("t", "x") and s.attrs["units"] == "cm" and s.x.attrs["units"] == "cm"
    w = run.spacetime("wall_line")
    assert w.dims == ("t", "y")
    with pytest.raises(ha.InputError, match="surface' or 'wall_line"):
        run.spacetime("heights")


def test_events_are_the_event_catalog(api_archive):
    arch = ha.open_archive(api_archive)
    df = arch.run("fixed-a").events()
    ref = run_events(Repository.open(api_archive).read(), "fixed-a")["events"]
    assert len(df) == len(ref) > 0
    for i, e in enumerate(ref):
        for k, v in e.items():
            got = df[k].iloc[i]
            assert (v is None and pd.isna(got)) or got == v, (i, k, got, v)
    assert df.attrs["units"]["t_s"] == "s" and df.attrs["units"]["dX_cm"] == "cm"


def test_compare_is_compare_json(api_archive, tmp_path):
    """The result is the CLI's document; its tables are DataFrames; plot writes Fig. 5."""
    from typer.testing import CliRunner

    from heaparchive._cli.app import app
    from heaparchive._json import dumps

    arch = ha.open_archive(api_archive)
    cmp = arch.compare()
    res = CliRunner().invoke(app, ["compare", "--archive", str(api_archive), "--json"])
    assert res.exit_code == 0, res.output
    assert json.loads(res.stdout) == json.loads(dumps(cmp.result))
    assert list(cmp.predictions.index) == ["variable-c"]
    assert cmp.predictions.loc["variable-c", "X_c_pred_cm"] == cmp.result["predictions"][0]["X_c_pred_cm"]
    assert len(cmp.groups) == len(cmp.result["groups"]) == 1
    assert cmp.overall["n_runs"] == 2 and cmp.table().strip()
    out = cmp.plot(tmp_path / "fig5.png")
    assert out.stat().st_size > 10_000
    with pytest.raises(ha.InputError, match="--uncertainty"):
        arch.compare(uncertainty="exact")


def test_history_and_a_tagged_version(api_archive):
    arch = ha.open_archive(api_archive)
    h = arch.history()
    assert list(h.columns) == ["snapshot", "time", "user", "command", "message", "tags"]
    assert h.loc[0, "tags"] == ["v1"] and h.loc[0, "snapshot"] == arch.snapshot
    assert [v.id for v in arch.log()] == list(h.snapshot)
    old = arch.at(h.snapshot.iloc[1])  # before the last run's products
    assert old.snapshot == h.snapshot.iloc[1]
    assert old.runs()["processed"].sum() == 2
    assert ha.open_archive(api_archive, at="v1").snapshot == arch.snapshot
    with pytest.raises(ha.NotFoundError):
        ha.open_archive(api_archive, at="no-such-tag")
