"""NetCDF4 (HDF5) writer: one Dataset -> one CF-1.10 file. Knows nothing of the archive."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

from . import cf, nctext
from .writer import Writer

if TYPE_CHECKING:
    import xarray as xr

SUFFIX = ".nc"
COMPRESS = {"zlib": True, "complevel": 4, "shuffle": True}


def write_netcdf(ds: xr.Dataset, path: str | Path) -> Path:
    """Write `ds` as NetCDF4/HDF5 with CF encodings (NaN fill, none on coordinates).

    Every text (attribute or variable) is NC_CHAR in ASCII, the UTF-8 original
    beside it where it differs (`nctext`): readable by xarray/netCDF4, h5py,
    R ncdf4, MATLAB and Octave (which cannot read NC_STRING)."""
    path = Path(path)
    ds, text = nctext.char_dataset(ds)
    enc = cf.encoding(ds, compress=COMPRESS)
    for name, e in text.items():
        enc[name] = {**enc.get(name, {}), **e}
    ds.to_netcdf(path, mode="w", format="NETCDF4", engine="netcdf4", encoding=enc)
    return path


WRITER = Writer(
    name="netcdf", suffix=SUFFIX, write_run=write_netcdf, write_summary=write_netcdf, label="netcdf (CF-1.10 NetCDF4)",
    description="NetCDF4/HDF5, CF-1.10. Series area, X, theta, apex, h on the coordinate t; when measured, the "
                "space-time fields surface (t_video, xpos) and wall_line (t_video, ypos); the summary numbers as "
                "scalar variables; run metadata and provenance as global attributes.")
