"""A distributed scheduler is checked once, before any run: unreachable, no workers, or workers without
this heaparchive version are refused with one line naming the fix (exit 1), not once per run."""

from __future__ import annotations

import socket
import time

import pytest
from typer.testing import CliRunner

from heaparchive._cli.app import app
from heaparchive.archive.repo import Archive
from heaparchive.operations.ingest import ingest
from heaparchive.pipeline import schedule
from helpers import one_error_line, write_meta, write_video

runner = CliRunner()


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture
def two_runs(tmp_path):
    arch = tmp_path / "arch"
    for i in range(2):
        video = write_video(tmp_path / f"v{i}.avi", seed=20 + i)
        ingest(arch, video, write_meta(tmp_path / f"m{i}.json", run_id=f"run-{i}"))
    return arch


@pytest.fixture(scope="module")
def cluster():
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False, dashboard_address=None) as c:
        yield c


def test_unreachable_scheduler_refused_once_and_fast(two_runs):
    before = Archive.open(two_runs).head()
    t = time.monotonic()
    res = runner.invoke(app, ["process", "--all", "--scheduler", f"tcp://127.0.0.1:{_free_port()}",
                              "--archive", str(two_runs)])
    line = one_error_line(res, "not reachable within 5 s")
    assert "run without --scheduler" in line and "run-0" not in line
    assert time.monotonic() - t < 4 * schedule.CONNECT_TIMEOUT_S
    assert Archive.open(two_runs).head() == before


def test_workers_with_this_version_pass(cluster):
    schedule.check_scheduler(cluster.scheduler_address)


def test_workers_with_another_version_refused(cluster, two_runs, monkeypatch):
    monkeypatch.setattr(schedule, "__version__", "9.9.9")  # what this client runs; the workers have ours
    before = Archive.open(two_runs).head()
    res = runner.invoke(app, ["process", "--all", "--scheduler", cluster.scheduler_address, "--archive", str(two_runs)])
    from heaparchive import __version__
    line = one_error_line(res, f"has heaparchive {__version__}, not 9.9.9")
    assert "install heaparchive 9.9.9 on every worker" in line
    assert Archive.open(two_runs).head() == before


def test_version_problem():
    assert schedule.version_problem({"tcp://a:1": "0.1.0"}, "0.1.0") is None
    assert schedule.version_problem({}, "0.1.0") == "no worker is connected to it"
    why = schedule.version_problem({"tcp://a:1": "0.1.0", "tcp://b:2": ModuleNotFoundError("No module named "
                                                                                          "'heaparchive'"),
                                    "tcp://c:3": "0.0.9"}, "0.1.0")
    assert why == ("worker tcp://b:2 (and 1 more) cannot import heaparchive (ModuleNotFoundError: "
                   "No module named 'heaparchive'), not 0.1.0")


def test_probe_names_a_missing_package(cluster):
    """What a worker without heaparchive answers: the probe is evaluated there, the import error returned."""
    from distributed import Client

    with Client(cluster.scheduler_address, set_as_default=False) as c:
        got = c.run(eval, schedule._PROBE.replace("heaparchive", "heaparchive_not_installed"), on_error="return")
    [err] = got.values()
    assert isinstance(err, ModuleNotFoundError)
    assert "cannot import heaparchive (ModuleNotFoundError: No module named 'heaparchive_not_installed')" in \
        schedule.version_problem(got, "0.1.0")
