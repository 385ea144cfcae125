"""The report in a real browser (headless Chromium): every page loads with no console message,
every link resolves to a file of the report, the catalog sorts and filters, and the screenshots
of the index and a run page are not blank."""

from __future__ import annotations

import pytest

from browser_helpers import chromium, distinct_colours, load, screenshot
from heaparchive.archive import query
from heaparchive.archive.repo import Archive
from report_helpers import catalog_rows, local_target, parse
from heaparchive.outputs import MARK


def _pages(out):
    return sorted(out.rglob("*.html"))


def test_every_link_resolves_offline(built_report):
    out, _ = built_report
    seen = set()
    for page in _pages(out):
        for link in parse(page).links:
            target = local_target(page, link)
            if target is not None:
                assert target.is_file(), f"{page.relative_to(out)}: broken link {link!r}"
                seen.add(target.relative_to(out.resolve()).as_posix())
    # the folder's own-output mark (`heaparchive.outputs.MARK`, what --force checks) is no page of the site
    every = {p.relative_to(out).as_posix() for p in out.rglob("*") if p.is_file() and p.name != MARK}
    assert every - seen == set(), "files no page links to"


def test_the_console_check_sees_errors(tmp_path):
    """The check below can fail: a script error and console.error both show up."""
    exe = chromium()
    bad = tmp_path / "bad.html"
    bad.write_text('<!doctype html><html><head><link rel="icon" href="data:,"></head><body>'
                   '<script>console.error("boom"); missingFunction();</script></body></html>')
    _, console = load(exe, bad.as_uri(), tmp_path / "profile")
    assert any("boom" in ln for ln in console) and any("missingFunction" in ln for ln in console)


def test_every_page_loads_without_console_messages(built_report, tmp_path):
    exe = chromium()
    out, _ = built_report
    pages = _pages(out)
    assert len(pages) == 2 + 4
    for page in pages:
        dom, console = load(exe, page.as_uri(), tmp_path / "profile")
        assert console == [], f"{page.relative_to(out)}: {console}"
        assert "</html>" in dom and "heaparchive report" in dom
    dom, _ = load(exe, (out / "index.html").as_uri(), tmp_path / "profile")
    assert 'data-ready="1"' in dom and "4 of 4 runs shown" in dom  # the script ran to its end


def _sort_key(row):
    v = row["X_c_cm"] if row["X_c_cm"] is not None else row["X_c_min_cm"]
    return (v is None, -(v or 0.0))


def test_catalog_sorts_and_filters_in_the_browser(built_report, report_archive, tmp_path):
    exe = chromium()
    out, _ = built_report
    rows = query.catalog(Archive.open(report_archive[0]).read().root)
    url = (out / "index.html").as_uri()
    dom, console = load(exe, url + "#sort=X_c_cm&desc=1", tmp_path / "profile")
    assert console == []
    assert [r for r, _ in catalog_rows(dom)] == [r["run_id"] for r in sorted(rows, key=_sort_key)]
    dom, _ = load(exe, url + "#q=variable", tmp_path / "profile")
    assert [r for r, hidden in catalog_rows(dom) if not hidden] == ["variable-h06"]
    assert "1 of 4 runs shown" in dom
    dom, _ = load(exe, url + "#mode=fixed&quality=ok", tmp_path / "profile")
    expected = sorted(r["run_id"] for r in rows if r["mode"] == "fixed" and r["quality"] == "ok")
    assert expected and sorted(r for r, hidden in catalog_rows(dom) if not hidden) == expected


@pytest.mark.parametrize("page", ["index.html", "runs/fixed-h05.html"])
def test_screenshots_are_not_blank(built_report, tmp_path, page):
    exe = chromium()
    out, _ = built_report
    png = tmp_path / "shot.png"
    console = screenshot(exe, (out / page).as_uri(), png, tmp_path / "profile")
    assert console == []
    assert distinct_colours(png) > 16, f"{page}: the screenshot is (nearly) blank"
