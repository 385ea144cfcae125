"""NetCDF4 (HDF5) writer: one Dataset -> one CF-1.10 file. Knows nothing of the archive."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

from . import cf
from .writer import Writer

if TYPE_CHECKING:
    import xarray as xr

SUFFIX = ".nc"
COMPRESS = {"zlib": True, "complevel": 4, "shuffle": True}


def write_netcdf(ds: xr.Dataset, path: str | Path) -> Path:
    """Write `ds` as NetCDF4/HDF5 with CF encodings (NaN fill, none on coordinates).

    Text variables are netCDF-4 strings; readable by xarray/netCDF4, h5py and
    MATLAB ncread/h5read."""
    path = Path(path)
    ds.to_netcdf(path, mode="w", format="NETCDF4", engine="netcdf4", encoding=cf.encoding(ds, compress=COMPRESS))
    return path


WRITER = Writer(
    name="netcdf", suffix=SUFFIX, write_run=write_netcdf, write_summary=write_netcdf, label="netcdf (CF-1.10 NetCDF4)",
    description="NetCDF4/HDF5, CF-1.10. Series area, X, theta, apex, h on the coordinate t; when measured, the "
                "space-time fields surface (t_video, xpos) and wall_line (t_video, ypos); the summary numbers as "
                "scalar variables; run metadata and provenance as global attributes.")
