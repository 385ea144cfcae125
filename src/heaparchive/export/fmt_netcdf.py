"""NetCDF4 (HDF5) writer: one Dataset -> one CF-1.10 file. Knows nothing of the archive."""

from __future__ import annotations

from pathlib import Path

import xarray as xr

from . import cf

SUFFIX = ".nc"
COMPRESS = {"zlib": True, "complevel": 4, "shuffle": True}


def write_netcdf(ds: xr.Dataset, path: str | Path) -> Path:
    """Write `ds` as NetCDF4/HDF5 with CF encodings (NaN fill, none on coordinates).

    Text variables are netCDF-4 strings; readable by xarray/netCDF4, h5py and
    MATLAB ncread/h5read."""
    path = Path(path)
    ds.to_netcdf(path, mode="w", format="NETCDF4", engine="netcdf4", encoding=cf.encoding(ds, compress=COMPRESS))
    return path
