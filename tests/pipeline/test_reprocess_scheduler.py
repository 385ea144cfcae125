"""Scale-out: `--scheduler ADDRESS` on a Dask distributed cluster gives bit-identical products."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from heaparchive._cli.app import app  # noqa: E402
from heaparchive.archive.repo import Archive  # noqa: E402
from heaparchive.operations.ingest import ingest  # noqa: E402
from heap_scenes import make_scene, products  # noqa: E402

runner = CliRunner()


@pytest.mark.slow
def test_local_cluster_gives_the_sequential_products(tmp_path):
    distributed = pytest.importorskip("distributed")
    s = make_scene(tmp_path / "scene", 8)
    seq, par = tmp_path / "seq", tmp_path / "par"
    rid = ingest(seq, s.video, s.meta, s.rig_log).run_id
    shutil.copytree(seq, par)
    shutil.rmtree(par / "cache", ignore_errors=True)
    res = runner.invoke(app, ["process", rid, "--archive", str(seq)])  # standard, one worker, 256-frame chunks
    assert res.exit_code == 0, res.output
    small_chunks = tmp_path / "small-chunks.toml"
    small_chunks.write_text((Path(__file__).resolve().parents[2] / "pipelines" / "standard.toml").read_text()
                            .replace("chunk_frames = 256", "chunk_frames = 64"))
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                                  dashboard_address=None, silence_logs=40) as cluster:
        with distributed.Client(cluster) as client, distributed.get_task_stream(client) as stream:
            res = runner.invoke(app, ["process", rid, "--pipeline", str(small_chunks), "--scheduler",
                                      cluster.scheduler_address, "--json", "--archive", str(par)])
            assert res.exit_code == 0, res.output
        chunks = [t for t in stream.data if "run_chunk" in str(t.get("key"))]
        assert len(chunks) >= 4 and len({t["worker"] for t in chunks}) == 2
    a, b = products(seq, rid), products(par, rid)
    assert a.keys() == b.keys() and "measure/surface" in a and "measure/wall_line" in a
    for k in a:
        assert a[k].dtype == b[k].dtype and a[k].shape == b[k].shape, k
        assert np.array_equal(a[k], b[k], equal_nan=True), f"{k} differs between sequential and distributed"
    pa = Archive.open(seq).read().root[f"runs/{rid}/products"].attrs
    pb = Archive.open(par).read().root[f"runs/{rid}/products"].attrs
    assert pa["summary"] == pb["summary"]
    assert pa["provenance"]["steps"] == pb["provenance"]["steps"]  # chunking is not part of the keys
