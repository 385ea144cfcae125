"""Reprocessing does only what is needed: stale runs only, per-step provenance, one at a time, failures named."""

from __future__ import annotations

import json
import shutil
import tomllib
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from heaparchive._cli.app import app  # noqa: E402
from heaparchive.archive import layout  # noqa: E402
from heaparchive.archive.location import parse_location  # noqa: E402
from heaparchive.archive.repo import Archive  # noqa: E402
from heaparchive.operations.ingest import ingest  # noqa: E402
from heaparchive.pipeline import stages  # noqa: E402
from heaparchive.pipeline.process import commit_products, compute_run, plan_run, process  # noqa: E402
from heaparchive.pipeline.spec import load_spec  # noqa: E402
from heaparchive.operations.reprocess import reprocess, single_instance  # noqa: E402
from heap_scenes import SceneCache, products  # noqa: E402

runner = CliRunner()

QUICK = tomllib.loads((Path(__file__).resolve().parents[2] / "pipelines" / "quick.toml").read_text())


def _toml(v) -> str:
    return ("true" if v else "false") if isinstance(v, bool) else json.dumps(v)


def spec_file(tmp_path, name: str, **changes: dict):
    """quick.toml with some parameters changed: spec_file(p, "x", transition={"plateau_min_s": 0.3})."""
    d = {k: (dict(v) if isinstance(v, dict) else v) for k, v in QUICK.items()}
    for section, kv in changes.items():
        d.setdefault(section, {}).update(kv)
    lines = [f"{k} = {_toml(v)}" for k, v in d.items() if not isinstance(v, dict)]
    for section, kv in d.items():
        if isinstance(kv, dict):
            lines += [f"[{section}]"] + [f"{k} = {_toml(v)}" for k, v in kv.items()]
    p = tmp_path / f"{name}.toml"
    p.write_text("\n".join(lines) + "\n")
    return p


def run(*args):
    return runner.invoke(app, [*map(str, args)])


@pytest.fixture(scope="module")
def scenes(tmp_path_factory):
    return SceneCache(tmp_path_factory.mktemp("scenes"))


@pytest.fixture(scope="module")
def _three(tmp_path_factory, scenes):
    """Runs a, b processed with quick; c only ingested."""
    arch = tmp_path_factory.mktemp("three") / "arch"
    ids = [ingest(arch, s.video, s.meta, s.rig_log).run_id for s in (scenes.get(i) for i in (5, 6, 7))]
    process(arch, ids[:2], load_spec("quick"), keep_going=False)
    return arch, ids


@pytest.fixture
def three(_three, tmp_path):
    src, ids = _three
    arch = tmp_path / "arch"
    shutil.copytree(src, arch)
    return arch, ids


def _commits_since(arch, sid):
    out = []
    for v in Archive.open(arch).history():
        if v.id == sid:
            return out
        out.append(v)
    raise AssertionError(f"{sid} not in history")


def test_stale_only_recomputes_exactly_the_stale_runs(three, tmp_path):
    arch, (a, b, c) = three
    tr = spec_file(tmp_path, "tr", transition={"plateau_min_s": 0.3})
    res = run("process", b, "--pipeline", tr, "--archive", arch)  # b is now stale for quick (analysis only)
    assert res.exit_code == 0, res.output
    head = Archive.open(arch).head()
    a_before = products(arch, a)

    res = run("reprocess", "--pipeline", "quick", "--dry-run", "--json", "--archive", arch)
    assert res.exit_code == 0, res.output
    assert {p["run_id"]: p["action"] for p in json.loads(res.stdout)["plan"]} == \
        {a: "current", b: "analysis", c: "full"}
    res = run("reprocess", "--pipeline", "quick", "--dry-run", "--archive", arch)
    assert f"{b}: analysis" in res.stdout and "2 of 3 runs would be recomputed" in res.stdout
    assert Archive.open(arch).head() == head

    res = run("reprocess", "--pipeline", "quick", "--stale-only", "--json", "--archive", arch)
    assert res.exit_code == 0, res.output
    out = json.loads(res.stdout)
    rep = {r["run_id"]: r for r in out["runs"]}
    assert set(rep) == {b, c} and out["failed"] == []
    assert rep[b]["action"] == "analysis" and rep[b]["frames_decoded"] == 0
    assert rep[c]["action"] == "full" and rep[c]["frames_decoded"] > 0
    new = _commits_since(arch, head)
    assert sorted(v.metadata["run_id"] for v in new) == sorted([b, c])
    assert all(v.metadata["command"] == "process" and v.metadata["pipeline"] == "quick" for v in new)
    changed = Archive.open(arch).diff(head)
    touched = {p for paths in changed.values() for p in paths}
    assert not [p for p in touched if p.startswith(f"/runs/{a}")], touched
    after = products(arch, a)
    assert a_before.keys() == after.keys() and all(np.array_equal(a_before[k], after[k], equal_nan=True) for k in after)

    # nothing stale: no commit, says so, exit 0
    head = Archive.open(arch).head()
    res = run("reprocess", "--pipeline", "quick", "--stale-only", "--archive", arch)
    assert res.exit_code == 0, res.output
    assert "all 3 runs are current" in res.stdout and "no commit made" in res.stdout
    assert Archive.open(arch).head() == head


def test_transition_change_redoes_analysis_only(three, tmp_path):
    arch, (a, b, c) = three
    before = products(arch, a)
    head = Archive.open(arch).head()
    tr = spec_file(tmp_path, "tr", transition={"plateau_min_s": 0.3})
    [rep] = process(arch, [a], load_spec(tr), keep_going=False)
    assert rep.status == "processed" and rep.action == "analysis" and rep.frames_decoded == 0
    d = Archive.open(arch).diff(head)
    touched = {p for paths in d.values() for p in paths}
    assert not [p for p in touched if p.startswith(f"/runs/{a}/products/measure")], touched
    assert f"/runs/{a}/products/series" in d["new_groups"] | d["updated_groups"]
    after = products(arch, a)
    for k in (k for k in before if k.startswith("measure/")):
        np.testing.assert_array_equal(before[k], after[k])
    prov = Archive.open(arch).read().root[f"runs/{a}/products"].attrs["provenance"]
    assert prov["steps"]["measure"]["reused"] is True
    assert prov["pipeline_spec"]["transition"]["plateau_min_s"] == 0.3
    assert prov["pipeline_sha256"] == load_spec(tr).sha256
    # the same spec again: current; and quick itself is now stale for `a` (analysis only)
    assert process(arch, [a], load_spec(tr))[0].status == "current"
    [rp] = [plan_run(Archive.open(arch).read().root, a, load_spec("quick"))]
    assert rp.action == "analysis"


@pytest.mark.parametrize("section,change,action", [
    ("decode", {"stride": 3}, "full"),
    ("decode", {"background_s": 1.0}, "full"),
    ("products", {"surface": True}, "full"),
    ("measure", {"threshold": 0.55}, "full"),
    ("decode", {"chunk_frames": 64}, "current"),
    ("transition", {"min_fit_s": 1}, "current"),  # the default 1.0, written as an integer
])
def test_what_other_changes_redo(three, tmp_path, section, change, action):
    arch, (a, b, c) = three
    root = Archive.open(arch).read().root
    assert plan_run(root, a, load_spec(spec_file(tmp_path, "x", **{section: change}))).action == action


def test_second_reprocess_exits_0_while_one_runs(three):
    arch, ids = three
    head = Archive.open(arch).head()
    with single_instance(parse_location(arch)) as got:
        assert got
        res = run("reprocess", "--pipeline", "quick", "--archive", arch)
        assert res.exit_code == 0, res.output
        assert "another heaparchive reprocess is running" in res.stdout
        res = run("reprocess", "--pipeline", "quick", "--json", "--archive", arch)
        assert res.exit_code == 0 and "another" in json.loads(res.stdout)["skipped"]
        # process and ingest are not blocked by a running reprocess (they wait only for the commit lock)
        assert run("process", ids[2], "--pipeline", "quick", "--archive", arch).exit_code == 0
    assert Archive.open(arch).head() != head
    assert run("reprocess", "--pipeline", "quick", "--archive", arch).exit_code == 0


@pytest.mark.parametrize("exc", [ValueError("degenerate fit"), KeyError("missing column")])
def test_a_failing_run_is_named_the_others_committed(three, monkeypatch, exc):
    arch, (a, b, c) = three
    real = stages.analyse
    bad_meta_id = layout.run_group(Archive.open(arch).read().root, b).attrs["metadata"]["run_id"]

    def analyse(m, meta, rig, spec, **kw):
        if meta.get("run_id") == bad_meta_id:
            raise exc
        return real(m, meta, rig, spec)

    monkeypatch.setattr(stages, "analyse", analyse)
    res = run("reprocess", "--pipeline", "standard", "--archive", arch)
    assert res.exit_code == 1, res.output
    assert f"{b}: FAILED: " in res.stderr and type(exc).__name__ in res.stderr
    assert "Traceback" not in res.output
    assert res.stdout.strip().splitlines()[-1] == "2 processed, 0 current, 1 failed"
    root = Archive.open(arch).read().root
    provs = {r: root[f"runs/{r}/products"].attrs["provenance"]["pipeline"] if f"runs/{r}/products" in root else None
             for r in (a, b, c)}
    assert provs == {a: "standard", b: "quick", c: "standard"}


def test_concurrent_change_of_the_measure_is_caught_at_commit(three, tmp_path):
    """Plan and compute an analysis-only update; another writer replaces the measure meanwhile:
    our commit writes the measure its series came from, so products and provenance agree."""
    arch, (a, b, c) = three
    spec = load_spec(spec_file(tmp_path, "tr", transition={"plateau_min_s": 0.3}))
    A = Archive.open(arch)
    rp = plan_run(A.read().root, a, spec)
    assert rp.action == "analysis"
    snap = A.head()
    measure, series, summary, _ = compute_run(A, a, spec, rp)
    quick_measure = {k: v for k, v in products(arch, a).items() if k.startswith("measure/")}
    other = spec_file(tmp_path, "other", decode={"stride": 5})
    assert process(arch, [a], load_spec(other))[0].action == "full"  # the other writer
    sid = commit_products(A, a, spec, rp, measure=measure, series=series, summary=summary, input_snapshot=snap)
    assert sid is not None
    g = Archive.open(arch).read().root[f"runs/{a}/products"]
    assert g.attrs["provenance"]["steps"]["measure"]["key"] == rp.m_key
    assert g.attrs["provenance"]["steps"]["measure"]["reused"] is False
    now = {k: v for k, v in products(arch, a).items() if k.startswith("measure/")}
    assert now.keys() == quick_measure.keys()
    for k in now:
        np.testing.assert_array_equal(now[k], quick_measure[k])
    assert plan_run(Archive.open(arch).read().root, a, spec).action == "current"


def test_products_another_writer_made_current_are_not_committed_twice(three):
    arch, (a, b, c) = three
    spec = load_spec("quick")
    A = Archive.open(arch)
    rp = plan_run(A.read().root, c, spec)
    out = compute_run(A, c, spec, rp)
    assert process(arch, [c], spec)[0].status == "processed"  # the other writer was faster
    head = Archive.open(arch).head()
    assert commit_products(A, c, spec, rp, measure=out[0], series=out[1], summary=out[2],
                           input_snapshot=head) is None
    assert Archive.open(arch).head() == head


def test_reprocess_as_a_library_call(three, tmp_path):
    arch, (a, b, c) = three
    quick = load_spec("quick")
    head = Archive.open(arch).head()

    dry = reprocess(arch, quick, dry_run=True)
    assert [(p.run_id, p.action) for p in dry.plans] == [(a, "current"), (b, "current"), (c, "full")]
    assert dry.to_dict() == {"dry_run": True, "pipeline": "quick", "pipeline_sha256": quick.sha256,
                             "plan": [{"run_id": a, "action": "current"}, {"run_id": b, "action": "current"},
                                      {"run_id": c, "action": "full"}]}
    with single_instance(parse_location(arch)) as got:
        assert got
        held = reprocess(arch, quick)
    assert held.to_dict() == {"runs": [], "failed": [],
                              "skipped": "another heaparchive reprocess is running on this archive; nothing done"}
    assert held.exit_code == 0 and Archive.open(arch).head() == head

    done = reprocess(Archive.open(arch), quick)
    assert [r.run_id for r in done.reports] == [c] and done.reports[0].status == "processed"
    assert done.counts() == {"processed": 1, "current": 2, "failed": 0} and done.exit_code == 0
    d = done.to_dict()
    assert list(d) == ["runs", "failed", "pipeline", "pipeline_sha256"]
    assert d["failed"] == [] and d["runs"] == [done.reports[0].to_dict()] and d["pipeline_sha256"] == quick.sha256
    assert [v.metadata["run_id"] for v in _commits_since(arch, head)] == [c]

    again = reprocess(arch, quick)
    assert again.reports == [] and again.to_dict() == {
        "runs": [], "failed": [], "message": "all 3 runs are current with pipeline quick; no commit made"}
