"""Zarr writer: one Dataset -> one consolidated Zarr store (a folder). Knows nothing of the archive.

Zarr format 2 is written: zarr-python 2 and 3 and xarray read it (format 3
readers are fewer). netCDF-C's NCZarr does not read these stores correctly
(docs/export.md). The variables and attributes are the Dataset's (text in
UTF-8; the NetCDF writer transliterates it to ASCII), so `xarray.open_zarr`
and `xarray.open_dataset` give the same values.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

from . import cf
from .writer import Writer

if TYPE_CHECKING:
    import xarray as xr

SUFFIX = ".zarr"
ZARR_FORMAT = 2


def write_zarr(ds: xr.Dataset, path: str | Path) -> Path:
    path = Path(path)
    ds.to_zarr(path, mode="w-", zarr_format=ZARR_FORMAT, consolidated=True, encoding=cf.encoding(ds))
    return path


WRITER = Writer(
    name="zarr", suffix=SUFFIX, write_run=write_zarr, write_summary=write_zarr, folder=True,
    description="Zarr (format 2, consolidated) stores holding the same variables and attributes as the NetCDF files.")
