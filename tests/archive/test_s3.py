"""Archives on object storage (s3://bucket/prefix), against a local S3-compatible server (moto_server).

The server listens on 127.0.0.1 only and is stopped at the end; the tests are
skipped when moto is not installed or the server does not come up.
"""

from __future__ import annotations

import json
import os
import shutil
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest
from typer.testing import CliRunner

from heaparchive._cli.app import app
from heaparchive.archive import layout
from heaparchive.archive.repo import Archive
from heap_scenes import CLI, check_run_complete

runner = CliRunner()


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def s3(tmp_path_factory):
    """Env vars pointing at a fresh moto_server with a bucket `heaps`."""
    exe = shutil.which("moto_server") or str(Path(sys.executable).parent / "moto_server")
    if not Path(exe).exists():
        pytest.skip("moto_server not installed (pip install 'moto[server]')")
    boto3 = pytest.importorskip("boto3")
    port = _free_port()
    log = open(tmp_path_factory.mktemp("moto") / "moto.log", "w")
    proc = subprocess.Popen([exe, "-H", "127.0.0.1", "-p", str(port)], stdout=log, stderr=subprocess.STDOUT)
    env = {"AWS_ACCESS_KEY_ID": "test", "AWS_SECRET_ACCESS_KEY": "test", "AWS_REGION": "us-east-1",
           "AWS_ENDPOINT_URL": f"http://127.0.0.1:{port}",
           "HEAPARCHIVE_CACHE": str(tmp_path_factory.mktemp("s3cache"))}
    try:
        deadline = time.monotonic() + 20
        while True:
            try:
                with socket.create_connection(("127.0.0.1", port), timeout=0.5):
                    break
            except OSError:
                if proc.poll() is not None or time.monotonic() > deadline:
                    pytest.skip("moto_server did not start")
                time.sleep(0.1)
        client = boto3.client("s3", endpoint_url=env["AWS_ENDPOINT_URL"], region_name="us-east-1",
                              aws_access_key_id="test", aws_secret_access_key="test")
        client.create_bucket(Bucket="heaps")
        yield env
    finally:
        proc.terminate()
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
        log.close()


@pytest.fixture
def s3env(s3, monkeypatch):
    for k, v in s3.items():
        monkeypatch.setenv(k, v)
    return s3


def _ok(*args):
    res = runner.invoke(app, [*map(str, args)])
    assert res.exit_code == 0, res.output
    return res


def test_s3_archive_round_trip(s3env, scenes):
    url = "s3://heaps/lab/archive-1"
    s1 = scenes.get(40)
    res = runner.invoke(app, ["runs", "--archive", url])
    assert res.exit_code == 1 and "no archive at s3://heaps/lab/archive-1" in res.stderr
    out = json.loads(_ok("ingest", s1.video, "--meta", s1.meta, "--rig-log", s1.rig_log, "--json",
                         "--archive", url).stdout)
    assert out["status"] == "ingested"
    again = json.loads(_ok("ingest", s1.video, "--meta", s1.meta, "--json", "--archive", url).stdout)
    assert again["status"] == "exists"
    a = Archive.open(url)
    check_run_complete(a.read().root, s1.run_id, s1.video.read_bytes())
    rep = json.loads(_ok("process", "--all", "--pipeline", "quick", "--json", "--archive", url).stdout)
    assert [r["status"] for r in rep["runs"]] == ["processed"]
    _ok("tag", "v1", "--archive", url)
    shown = json.loads(_ok("show", s1.run_id, "--at", "v1", "--json", "--archive", url).stdout)
    assert shown["provenance"]["pipeline"] == "quick"
    log = json.loads(_ok("log", "--json", "--archive", url).stdout)
    assert [e["metadata"].get("command") for e in log[:3]] == ["process", "ingest", "init"]
    res = _ok("reprocess", "--pipeline", "quick", "--archive", url)
    assert "no commit made" in res.stdout
    res = runner.invoke(app, ["tag", "v1", "--archive", url])
    assert res.exit_code == 1 and "already exists" in res.stderr
    dry = json.loads(_ok("gc", "--dry-run", "--json", "--archive", url).stdout)
    assert dry["dry_run"] is True


def test_concurrent_ingests_on_s3_retry_their_conflicts(s3env, scenes):
    """No lock on object stores: concurrent commits conflict (root attributes) and are retried."""
    url = "s3://heaps/lab/concurrent"
    ss = [scenes.get(41 + i, duration_s=10) for i in range(4)]
    env = {**os.environ, **s3env}
    procs = [subprocess.Popen([*CLI, "ingest", s.video, "--meta", s.meta, "--json", "--archive", url],
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env) for s in ss]
    outs = []
    for p in procs:
        out, err = p.communicate(timeout=120)
        assert p.returncode == 0, err
        outs.append(json.loads(out))
    a = Archive.open(url)
    hist = {v.id for v in a.history()}
    assert {o["snapshot"] for o in outs} <= hist
    root = a.read().root
    assert layout.run_ids(root) == sorted(s.run_id for s in ss)
    assert len(layout.sha_index(root)) == 4
    for s in ss:
        check_run_complete(root, s.run_id, s.video.read_bytes())
