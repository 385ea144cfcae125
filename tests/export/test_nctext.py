"""NetCDF files hold no NC_STRING (MATLAB and Octave cannot read it): every text is NC_CHAR, in ASCII,
with the UTF-8 original beside a transliterated one."""

from __future__ import annotations

import json

import h5py
import netCDF4
import pytest

from export_helpers import MATERIAL
from heaparchive.export import cf
from heaparchive.export.nctext import ascii_text


def _vlen_strings(path) -> list[str]:
    """Every attribute or dataset of an HDF5 file whose type is a variable-length string (NC_STRING)."""
    found = []

    def attrs(name, obj):
        for k in obj.attrs:
            t = obj.attrs.get_id(k).get_type()
            if t.get_class() == h5py.h5t.STRING and t.is_variable_str():
                found.append(f"{name}@{k}")
        if isinstance(obj, h5py.Dataset) and h5py.check_string_dtype(obj.dtype) is not None \
                and h5py.check_string_dtype(obj.dtype).length is None:
            found.append(name)

    with h5py.File(path, "r") as f:
        attrs("/", f)
        f.visititems(attrs)
    return found


@pytest.mark.parametrize("name", ["runs/tiny-run.nc", "runs/frames-run.nc", "summary.nc"])
def test_no_nc_string_anywhere(bundles, name):
    assert _vlen_strings(bundles["netcdf"].outdir / name) == []


def test_non_ascii_text_is_transliterated_and_kept(bundles):
    out = bundles["netcdf"].outdir
    with netCDF4.Dataset(out / "runs" / "tiny-run.nc") as f:
        assert f.getncattr("references").isascii() and "Martinez" in f.getncattr("references")
        assert f.getncattr("references_utf8") == cf.REFERENCE   # NC_CHAR holding the UTF-8 bytes
        assert f.getncattr("material") == "arena de Canon (Martinez)"
        assert f.getncattr("material_utf8") == MATERIAL
        assert json.loads(f.getncattr("metadata_json"))["material"]["name"] == MATERIAL  # JSON escapes: ASCII
    with netCDF4.Dataset(out / "summary.nc") as f:
        v = f.variables["material"]
        assert v.dtype == "S1" and v.dimensions[0] == "run"
        assert list(v[:]) == ["test sand", "arena de Canon (Martinez)"]  # netCDF4 joins the chars (_Encoding)
        assert json.loads(v.getncattr("values_utf8")) == ["test sand", MATERIAL]
        assert "values_utf8" not in f.variables["mode"].ncattrs()  # only where a value changed


def test_ascii_text():
    assert ascii_text("Martínez, Ñandú, Ærø") == "Martinez, Nandu, ?r?"
    assert ascii_text("plain") == "plain"
    assert ascii_text("θ_s 5°") == "?_s 5?"


@pytest.mark.parametrize("fmt,suffix,engine", [("netcdf", ".nc", "netcdf4"), ("zarr", ".zarr", "zarr")])
def test_one_schema_per_file_kind(bundles, fmt, suffix, engine):
    """n_avalanches has the same dtype and _FillValue whether it is missing (frames-run) or not (tiny-run),
    and both run files have the same scalar variables."""
    import xarray as xr

    out = bundles[fmt].outdir
    opened = [xr.open_dataset(out / "runs" / f"{r}{suffix}", decode_cf=False, engine=engine)
              for r in ("tiny-run", "frames-run")]
    schemas = [{k: (str(v.dtype), repr(v.attrs.get("_FillValue"))) for k, v in ds.variables.items() if not v.ndim}
               for ds in opened]
    assert schemas[0] == schemas[1]
    assert schemas[0]["n_avalanches"][0] == "int32" and int(opened[1]["n_avalanches"].attrs["_FillValue"]) == -1
    assert [int(ds["n_avalanches"].values) for ds in opened] == [12, -1]
