"""GNU Octave (what MATLAB users have at hand) reads a real exported bundle through its netCDF package:
ncinfo of every file, ncread of a series and of a summary text column, ncreadatt of units and of
global text attributes. Debian's octave and octave-netcdf are installed by .ci/run; locally the test
skips when they are missing (and fails in CI)."""

from __future__ import annotations

import json
import subprocess

import numpy as np
import pytest
import xarray as xr

from helpers import in_ci, need_program

SCRIPT = r"""
pkg load netcdf;
f = "{run}";
i = ncinfo(f);
printf("run_vars=%d\n", numel(i.Variables));
s = ncinfo("summary.nc");
printf("summary_vars=%d\n", numel(s.Variables));
X = ncread(f, "X");
printf("X=%s\n", sprintf("%.17g ", X));
printf("X_units=%s\n", ncreadatt(f, "X", "units"));
printf("X_c_stderr_units=%s\n", ncreadatt(f, "X_c_cm_stderr", "units"));
printf("references=%s\n", ncreadatt(f, "/", "references"));
printf("quality=%s\n", ncreadatt(f, "/", "quality"));
ids = ncread("summary.nc", "run_id");
printf("run_id=%s\n", strtrim(ids(:, 1)'));
mat = ncread("summary.nc", "material");
printf("material=%s\n", strtrim(mat(:, 1)'));
printf("h_cm_stderr=%.17g\n", ncread("summary.nc", "h_cm_stderr"));
"""


@pytest.fixture(scope="module")
def octave() -> str:
    """The octave program with its netcdf package (skip or, in CI, fail before building anything)."""
    exe = need_program("octave", "Debian packages octave and octave-netcdf")
    r = subprocess.run([exe, "--no-gui", "--norc", "--quiet", "--eval", "pkg load netcdf"],
                       capture_output=True, text=True, timeout=120)
    if r.returncode != 0:
        msg = f"octave's netcdf package is missing (Debian package octave-netcdf): {r.stderr.strip()[:200]}"
        if in_ci():
            pytest.fail(msg)
        pytest.skip(msg)
    return exe


@pytest.fixture(scope="module")
def real_bundle(octave, tmp_path_factory):
    """A synthetic run (320x240, 8 s) ingested, processed with the standard pipeline and exported."""
    from heaparchive.export import export_bundle
    from heaparchive.operations.ingest import ingest
    from heaparchive.pipeline.process import process
    from heaparchive.pipeline.spec import load_spec
    from heaparchive.synth import generate

    base = tmp_path_factory.mktemp("octave")
    scene = generate(base / "scene", stem="oct", seed=3, width_px=320, height_px=240, fps=15, codec="mjpeg",
                     duration_s=8)
    meta = json.loads(scene.meta.read_text())
    meta["material"]["name"] = "arena de Martínez"  # non-ASCII text in a summary column
    scene.meta.write_text(json.dumps(meta, ensure_ascii=False), encoding="utf-8")
    rid = ingest(base / "arch", scene.video, scene.meta, scene.rig_log).run_id
    [rep] = process(base / "arch", [rid], load_spec("standard"))
    assert rep.status == "processed", rep.error
    export_bundle(base / "arch", base / "bundle")
    return base / "bundle", rid


def _run(exe: str, script: str, cwd) -> dict[str, str]:
    r = subprocess.run([exe, "--no-gui", "--norc", "--quiet", "--eval", script], cwd=cwd,
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    # Octave 7 prints "error: ignoring const execution_exception& while preparing to exit" at every exit
    errors = [ln for ln in r.stderr.splitlines() if "error" in ln.lower() and "while preparing to exit" not in ln]
    assert not errors, r.stderr
    return dict(line.split("=", 1) for line in r.stdout.splitlines() if "=" in line)


def test_octave_reads_the_bundle(octave, real_bundle):
    bundle, rid = real_bundle
    run = f"runs/{rid}.nc"
    got = _run(octave, SCRIPT.format(run=run), bundle)
    with xr.open_dataset(bundle / run) as ds, xr.open_dataset(bundle / "summary.nc") as sm:
        assert int(got["run_vars"]) == len(ds.variables)
        X = np.array([float(v) for v in got["X"].split()])
        np.testing.assert_array_equal(X, ds["X"].values)  # %.17g: every bit
        assert got["X_units"] == ds["X"].attrs["units"] == "cm"
        assert got["X_c_stderr_units"] == "cm"
        assert got["quality"] == ds.attrs["quality"] and got["quality"] in ("ok", "suspect")
        assert int(got["summary_vars"]) == len(sm.variables)
        np.testing.assert_array_equal(float(got["h_cm_stderr"]), sm["h_cm_stderr"].values[0])
    assert got["run_id"] == rid
    assert got["material"] == "arena de Martinez"
    assert "Martinez, Batista-Leyva" in got["references"]
