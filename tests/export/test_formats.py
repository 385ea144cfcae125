"""The export formats are one registry: the bundle, its README and the CLI's --format choices come from it."""

from heaparchive._cli.cmd_export import Format
from heaparchive.export import FORMATS
from heaparchive.export.formats import WRITERS, help_text


def test_the_registry_lists_the_formats_in_order():
    assert FORMATS == ("netcdf", "csv", "zarr") == tuple(WRITERS)
    assert [f.value for f in Format] == list(FORMATS)
    assert help_text() == "netcdf (CF-1.10 NetCDF4), csv or zarr."


def test_each_writer_names_its_files():
    assert WRITERS["netcdf"].run_files("r1") == ["runs/r1.nc"] and WRITERS["netcdf"].summary_name == "summary.nc"
    assert WRITERS["csv"].run_files("r1") == ["runs/r1.csv", "runs/r1.json", "runs/r1_events.csv"]
    assert WRITERS["zarr"].run_files("r1") == ["runs/r1.zarr/"] and WRITERS["zarr"].summary_name == "summary.zarr/"
    assert all(w.description for w in WRITERS.values())
