"""Reading the report's HTML in tests: links, tables, text (stdlib html.parser)."""

from __future__ import annotations

from html.parser import HTMLParser
from pathlib import Path
from urllib.parse import unquote, urlsplit


class _Page(HTMLParser):
    def __init__(self):
        super().__init__(convert_charrefs=True)
        self.links: list[str] = []
        self.tables: dict[str, list[list[str]]] = {}
        self.rows: list[list[str]] = []
        self.text: list[str] = []
        self._table: str | None = None
        self._cell: list[str] | None = None

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        for key in ("href", "src"):
            if a.get(key) is not None:
                self.links.append(a[key])
        if tag == "table":
            self._table = a.get("id") or f"table{len(self.tables)}"
            self.tables[self._table] = []
        elif tag == "tr" and self._table is not None:
            self.tables[self._table].append([])
        elif tag in ("td", "th") and self._table is not None:
            self._cell = []

    def handle_endtag(self, tag):
        if tag in ("td", "th") and self._cell is not None and self._table is not None:
            self.tables[self._table][-1].append(" ".join(" ".join(self._cell).split()))
            self._cell = None
        elif tag == "table":
            self._table = None

    def handle_data(self, data):
        self.text.append(data)
        if self._cell is not None:
            self._cell.append(data)


def parse(path: Path) -> _Page:
    p = _Page()
    p.feed(path.read_text(encoding="utf-8"))
    p.close()
    return p


def text_of(path: Path) -> str:
    return " ".join(" ".join(parse(path).text).split())


def local_target(page: Path, link: str) -> Path | None:
    """The file a relative link of `page` names (None for an in-page anchor or a data: URL);
    an absolute or network URL is an error: the report must open offline."""
    if link.startswith("#") or link.startswith("data:"):
        return None
    parts = urlsplit(link)
    assert not parts.scheme and not parts.netloc, f"{page.name}: non-local link {link!r}"
    assert not parts.path.startswith("/"), f"{page.name}: absolute link {link!r}"
    return (page.parent / unquote(parts.path)).resolve()



class _Rows(HTMLParser):
    def __init__(self):
        super().__init__()
        self.rows: list[tuple[str, bool]] = []

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        if tag == "tr" and "data-run" in a:
            self.rows.append((a["data-run"], "hidden" in a))


def catalog_rows(html: str) -> list[tuple[str, bool]]:
    """The catalog's rows in document order: (run id, hidden)."""
    p = _Rows()
    p.feed(html)
    return p.rows
