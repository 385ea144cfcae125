"""Export: self-describing bundles of runs for collaborators (NetCDF4/CF-1.10, CSV, Zarr).

    export_bundle(archive, outdir, runs=..., where=..., fmt="netcdf", at=..., with_raw=..., force=...)
    verify_bundle(outdir)

Pieces (usable alone):
    dataset.run_dataset(root, run_id, ctx)    archive run -> CF xarray Dataset (the only archive reader)
    dataset.summary_dataset(datasets, ctx)    run Datasets -> one-row-per-run Dataset
    fmt_netcdf.write_netcdf(ds, path), fmt_zarr.write_zarr(ds, path),
    fmt_csv.write_series_csv(ds, path), fmt_csv.write_summary_csv(ds, path)
                                              writers: a Dataset in, files out; no archive
    raw.write_raw(run_group, dest)            --with-raw: inputs bit-exact
See docs/export.md.
"""

from .bundle import FORMATS, ExportResult, export_bundle
from .dataset import Context, run_dataset, summary_dataset
from .fmt_csv import write_series_csv, write_summary_csv
from .fmt_netcdf import write_netcdf
from .fmt_zarr import write_zarr
from .verify import BundleError, VerifyResult, verify_bundle

__all__ = ["FORMATS", "BundleError", "Context", "ExportResult", "VerifyResult", "export_bundle", "run_dataset",
           "summary_dataset", "verify_bundle", "write_netcdf", "write_series_csv", "write_summary_csv", "write_zarr"]
