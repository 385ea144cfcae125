"""Export: self-describing bundles of runs for collaborators (NetCDF4/CF-1.10, CSV, Zarr).

    export_bundle(archive, outdir, runs=..., where=..., fmt="netcdf", at=..., with_raw=..., force=...)
    verify_bundle(outdir)

Pieces (usable alone):
    dataset.run_dataset(root, run_id, ctx)    archive run -> CF xarray Dataset (the only archive reader)
    dataset.summary_dataset(datasets, ctx)    run Datasets -> one-row-per-run Dataset
    formats.WRITERS                           format name -> Writer (fmt_netcdf, fmt_csv, fmt_zarr):
    fmt_netcdf.write_netcdf(ds, path), fmt_zarr.write_zarr(ds, path),
    fmt_csv.write_series_csv(ds, path), fmt_csv.write_summary_csv(ds, path)
                                              writers: a Dataset in, files out; no archive
    raw.write_raw(run_group, dest)            --with-raw: inputs bit-exact
See docs/export.md.

The names below are imported on first use, so that `heaparchive.export.formats`
(the CLI's list of formats) does not import xarray.
"""

from __future__ import annotations

from .._lazy import lazy_attributes

_WHERE = {
    "FORMATS": "formats", "ExportResult": "bundle", "export_bundle": "bundle",
    "Context": "dataset", "run_dataset": "dataset", "summary_dataset": "dataset",
    "write_series_csv": "fmt_csv", "write_summary_csv": "fmt_csv", "write_netcdf": "fmt_netcdf",
    "write_zarr": "fmt_zarr", "BundleError": "verify", "VerifyResult": "verify", "verify_bundle": "verify",
}

__all__ = ["FORMATS", "BundleError", "Context", "ExportResult", "VerifyResult", "export_bundle", "run_dataset",
           "summary_dataset", "verify_bundle", "write_netcdf", "write_series_csv", "write_summary_csv", "write_zarr"]


__getattr__ = lazy_attributes(__name__, _WHERE, globals())
