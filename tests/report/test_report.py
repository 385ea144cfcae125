"""The report's content against the archive's own answers (catalog, show, compare) and the
synthetic truth; selection, refusals, and the report inside an export bundle."""

from __future__ import annotations

import pytest
from typer.testing import CliRunner

from report_scenes import PROCESSED, SCENES
from heaparchive.archive import query
from heaparchive._cli.app import app
from heaparchive.analysis.compare import compare
from heaparchive.archive.repo import Archive
from heaparchive.errors import NotFoundError
from heaparchive.report import build_report
from heaparchive.report.build import cell_length_cm
from heaparchive.report.pages import fmt_pm, fmt_value
from helpers import one_error_line
from report_helpers import parse, text_of

runner = CliRunner()


def _view(report_archive):
    return Archive.open(report_archive[0]).read()


def test_every_page_and_figure_is_written(built_report):
    out, files = built_report
    rel = sorted(p.relative_to(out).as_posix() for p in files)
    assert rel == sorted(p.relative_to(out).as_posix() for p in out.rglob("*") if p.is_file())
    expected = {".heaparchive-output.json", "index.html", "compare.html", "assets/report.css", "assets/report.js",
                "figures/compare.png",
                "figures/scaling.png", *(f"runs/{rid}.html" for rid in SCENES),
                *(f"figures/{rid}-{k}.png" for rid in PROCESSED for k in ("series", "spacetime"))}
    assert set(rel) == expected


def test_index_rows_are_the_catalog_with_stderrs(built_report, report_archive):
    out, _ = built_report
    view = _view(report_archive)
    rows = parse(out / "index.html").tables["catalog"]
    header, body = rows[0], rows[1:]
    by_id = {r[0]: dict(zip([h.split()[0] for h in header], r)) for r in body}
    assert sorted(by_id) == sorted(r["run_id"] for r in query.catalog(view.root))
    show = query.show_run(view, "fixed-h05")
    cell = by_id["fixed-h05"]["X_c"]
    assert cell == fmt_pm(show["X_c_cm"], show["X_c_cm_stderr"], digits=1)
    value = float(cell.split("±")[0])
    assert value == pytest.approx(report_archive[1]["fixed-h05"]["X_c_cm"], rel=0.05)  # the truth
    assert by_id["fixed-h1"]["X_c"].startswith(">") and by_id["fixed-h1"]["regime"] == "continuous"
    assert by_id["raw-only"]["quality"] == "not processed"
    for rid in PROCESSED:
        row = query.catalog_row(view.root, rid)
        assert by_id[rid]["quality"].split() == [row["quality"], *row["quality_flags"]]


def test_run_page_shows_summary_quality_calibration_provenance(built_report, report_archive):
    out, _ = built_report
    show = query.show_run(_view(report_archive), "fixed-h05")
    page = parse(out / "runs" / "fixed-h05.html")
    summary = {r[0].split()[0]: r[1:] for r in page.tables["summary"][1:]}
    assert summary["t_c_s"][:2] == [fmt_value(show["t_c_s"], show["t_c_s_stderr"]), f"{show['t_c_s_stderr']:.2g}"]
    assert summary["regime"][0] == "intermittent"
    cal = {r[0]: r[1:] for r in page.tables["calibration"][1:]}
    found = show["calibration"]["found"]
    assert cal["floor_row_px"] == [fmt_value(show["calibration"]["given"]["floor_row_px"]),
                                   fmt_value(found["floor_row_px"])]
    text = text_of(out / "runs" / "fixed-h05.html")
    for key in ("pipeline_sha256", "input_sha256", "snapshot"):
        assert show["provenance"][key] in text
    # the event table lists the run's avalanche catalog (`heaparchive events`), one row per event
    events = query.run_events(_view(report_archive), "fixed-h05")["events"]
    assert len(events) > 0 and len(page.tables["events"]) == len(events) + 1
    suspect = text_of(out / "runs" / "variable-h06.html")
    for f in show_flags(report_archive, "variable-h06"):
        assert f["name"] in suspect and f["message"] in suspect
    assert "Not processed yet" in text_of(out / "runs" / "raw-only.html")


def show_flags(report_archive, rid):
    return query.show_run(_view(report_archive), rid)["quality"]["flags"]


def test_compare_page_leaves_suspect_runs_out_as_compare_does(built_report, report_archive):
    out, _ = built_report
    rows = query.catalog(_view(report_archive).root)
    kept, suspect = query.leave_out_suspect(rows)
    assert suspect, "variable-h06 was chosen to fail a self-check (its metadata's px_per_cm 5 % off)"
    page = parse(out / "compare.html")
    text = text_of(out / "compare.html")
    for s in suspect:
        assert f"runs/{s['run_id']}.html" in page.links and all(f in text for f in s["flags"])
    groups = " ".join(" ".join(r) for r in page.tables["groups"])
    assert "fixed-h05" in groups and not any(s["run_id"] in groups for s in suspect)


def test_include_suspect_puts_the_prediction_in_the_table(report_archive, tmp_path):
    view = _view(report_archive)
    where = 'run_id in ["fixed-h05", "variable-h06"]'
    build_report(view, tmp_path / "site", where, include_suspect=True)
    rows = query.catalog(view.root, where)
    shows = [query.show_run(view, r["run_id"]) for r in rows]
    pred = compare(rows, length_cm=cell_length_cm(shows))["predictions"]
    assert [p["run_id"] for p in pred] == ["variable-h06"] and pred[0]["X_c_pred_cm"] is not None
    table = parse(tmp_path / "site" / "compare.html").tables["predictions"]
    assert table[1][0] == "variable-h06"
    assert table[1][3] == fmt_pm(pred[0]["X_c_pred_cm"], pred[0]["X_c_pred_err_cm"])


def test_where_selects_the_runs(report_archive, tmp_path):
    files = build_report(_view(report_archive), tmp_path / "site", 'mode == "fixed" and processed == True')
    pages = sorted(p.name for p in files if p.parent.name == "runs")
    assert pages == ["fixed-h05.html", "fixed-h1.html"]
    assert len(parse(tmp_path / "site" / "index.html").tables["catalog"]) == 1 + 2


def test_event_catalog_hook(report_archive, tmp_path, monkeypatch):
    event = {"t_s": 6.25, "plateau_start_s": 5.5, "plateau_s": 0.75, "dX_cm": 0.4, "partial": False}

    def run_events(view, run_id):
        if run_id != "fixed-h05":
            raise NotFoundError(f"no events for {run_id}")
        return {"run_id": run_id, "events": [event]}

    monkeypatch.setattr(query, "run_events", run_events, raising=False)
    build_report(_view(report_archive), tmp_path / "site", 'run_id in ["fixed-h05", "fixed-h1"]')
    table = parse(tmp_path / "site" / "runs" / "fixed-h05.html").tables["events"]
    assert table[1][:4] == ["6.25", "5.5", "0.75", "–"] and table[1][4] == "0.4" and table[1][-1] == "False"
    assert "No event catalog for this run." in text_of(tmp_path / "site" / "runs" / "fixed-h1.html")


def _cli(*args):
    return runner.invoke(app, [str(a) for a in args])


def test_cli_writes_and_refuses(report_archive, tmp_path):
    arch = report_archive[0]
    head = Archive.open(arch).head()
    res = _cli("report", tmp_path / "site", "--where", 'run_id == "fixed-h05"', "--archive", arch)
    assert res.exit_code == 0, res.output
    assert str(tmp_path / "site" / "index.html") in res.stdout
    before = {p: p.stat().st_mtime_ns for p in (tmp_path / "site").rglob("*")}
    one_error_line(_cli("report", tmp_path / "site", "--archive", arch), "holds an earlier report (pass --force")
    one_error_line(_cli("report", tmp_path / "new", "--where", "colour == 1", "--archive", arch), "unknown column")
    one_error_line(_cli("report", tmp_path / "new", "--at", "no-such-tag", "--archive", arch), "no-such-tag")
    assert not (tmp_path / "new").exists()
    assert {p: p.stat().st_mtime_ns for p in (tmp_path / "site").rglob("*")} == before
    (tmp_path / "other").mkdir()
    (tmp_path / "other" / "notes.txt").write_text("mine")
    one_error_line(_cli("report", tmp_path / "other", "--force", "--archive", arch),
                   "it holds notes.txt (no manifest of an earlier report)")
    assert (tmp_path / "other" / "notes.txt").read_text() == "mine"
    res = _cli("report", tmp_path / "site", "--force", "--where", 'run_id == "raw-only"', "--archive", arch)
    assert res.exit_code == 0, res.output
    assert sorted(p.name for p in (tmp_path / "site" / "runs").iterdir()) == ["raw-only.html"]
    assert Archive.open(arch).head() == head
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]  # no temporary folder left


def test_export_report_is_covered_by_verify(report_archive, tmp_path):
    arch = report_archive[0]
    res = _cli("export", tmp_path / "bundle", "--report", "--where", 'mode == "fixed"', "--archive", arch)
    assert res.exit_code == 0, res.output
    import json

    manifest = json.loads((tmp_path / "bundle" / "manifest.json").read_text())
    listed = {e["path"] for e in manifest["files"]}
    report_files = {p.relative_to(tmp_path / "bundle").as_posix() for p in (tmp_path / "bundle" / "report").rglob("*")
                    if p.is_file()}
    assert "report/index.html" in report_files and report_files <= listed
    assert manifest["export"]["with_report"] is True
    index = parse(tmp_path / "bundle" / "report" / "index.html").tables["catalog"]
    assert sorted(r[0] for r in index[1:]) == ["fixed-h05", "fixed-h1"]  # the exported runs, not raw-only
    assert _cli("verify", tmp_path / "bundle").exit_code == 0
    page = tmp_path / "bundle" / "report" / "runs" / "fixed-h05.html"
    page.write_text(page.read_text().replace("fixed-h05", "fixed-h5"))
    one_error_line(_cli("verify", tmp_path / "bundle"), "report/runs/fixed-h05.html")
