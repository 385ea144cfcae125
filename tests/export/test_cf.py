"""CF-1.10 compliance of the NetCDF files, checked by the IOOS compliance-checker, offline.

The checker's CF suite needs the CF standard-name table only when a file names a
`standard_name_vocabulary` version other than the packaged one (it then
downloads it); our files set no standard names and no vocabulary, so the
packaged table is used. The socket guard below makes any network use fail the
test instead of hanging or silently succeeding.
"""

from __future__ import annotations

import json
import socket

import pytest

pytest.importorskip("compliance_checker")

from compliance_checker.runner import CheckSuite, ComplianceChecker  # noqa: E402

SUITE = "cf:1.10"
pytestmark = pytest.mark.filterwarnings("ignore::DeprecationWarning")


@pytest.fixture
def no_network(monkeypatch):
    def refuse(*a, **k):
        raise OSError("network use in the compliance check")

    monkeypatch.setattr(socket.socket, "connect", refuse)
    monkeypatch.setattr(socket, "create_connection", refuse)


def _failures(path, tmp_path):
    CheckSuite.load_all_available_checkers()
    report = tmp_path / (path.name + ".json")
    ComplianceChecker.run_checker(str(path), [SUITE], 0, "strict", output_filename=str(report),
                                  output_format="json")
    r = json.loads(report.read_text())[SUITE]
    assert not r.get("errors"), r.get("errors")
    out = {}
    for prio in ("high_priorities", "medium_priorities", "low_priorities"):
        out[prio] = {i["name"]: i["msgs"] for i in r[prio] if i["value"][0] < i["value"][1]}
    return out


@pytest.mark.parametrize("name", ["runs/tiny-run.nc", "runs/frames-run.nc", "summary.nc"])
def test_cf_checker_passes(bundles, tmp_path, no_network, name):
    fails = _failures(bundles["netcdf"].outdir / name, tmp_path)
    assert fails["high_priorities"] == {}, fails
    # today the files pass every level; keep it that way
    assert fails["medium_priorities"] == {} and fails["low_priorities"] == {}, fails
