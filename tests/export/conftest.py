"""A small archive with three runs, built once per session:

    tiny-run     fixed-h, MJPEG video + rig log, processed with space-time fields (intermittent, suspect,
                 with stderrs; a non-ASCII material name)
    frames-run   variable-h, PNG frame folder, processed, series only (continuous, values missing)
    raw-only     ingested, not processed
plus a tag `v1` on the version after tiny-run was processed and before frames-run was.
"""

from __future__ import annotations

import json

import pytest

from export_helpers import MATERIAL, SUMMARY_A, SUMMARY_B, process_fake
from heaparchive.archive.repo import Archive
from heaparchive.operations.ingest import ingest
from helpers import RIG, write_frames, write_meta, write_video


@pytest.fixture(scope="session")
def archive_env(tmp_path_factory):
    base = tmp_path_factory.mktemp("export-archive")
    arch_path = base / "arch"
    inputs = base / "inputs"
    inputs.mkdir()
    video = write_video(inputs / "tiny.avi")
    rig = inputs / "tiny.rig.csv"
    rig.write_text(RIG)
    ingest(arch_path, video, write_meta(inputs / "tiny.json", institution="Test Lab", material__name=MATERIAL), rig)

    frames = write_frames(inputs / "frames_dir", n=8, size=(64, 48))
    meta_b = write_meta(inputs / "frames.json", run_id="frames-run", camera__fps=30.0, camera__floor_row_px=40,
                        camera__wall_col_px=2, feed={"mode": "variable", "h0_cm": 23.5})
    ingest(arch_path, frames, meta_b)

    video_c = write_video(inputs / "other.avi", seed=3, n=12)
    ingest(arch_path, video_c, write_meta(inputs / "other.json", run_id="raw-only"))

    arch = Archive.open(arch_path)
    process_fake(arch, "tiny-run", spacetime=True, summary=SUMMARY_A)
    arch.create_tag("v1")
    process_fake(arch, "frames-run", spacetime=False, summary=SUMMARY_B, seed=1)
    return {"archive": arch_path, "video": video, "rig": rig, "frames": frames,
            "meta": json.loads((inputs / "tiny.json").read_text())}


@pytest.fixture(scope="session")
def bundles(archive_env, tmp_path_factory):
    """One bundle per format (exported once; tests must not modify them)."""
    from heaparchive.export import export_bundle

    out = tmp_path_factory.mktemp("bundles")
    res = {}
    for fmt in ("netcdf", "csv", "zarr"):
        res[fmt] = export_bundle(archive_env["archive"], out / fmt, fmt=fmt)
    return res
