"""The Jinja2 environment of the report: templates and static assets shipped in this package."""

from __future__ import annotations

import shutil
from functools import lru_cache
from importlib import resources
from pathlib import Path

import jinja2

from . import pages

#: the local stylesheet and script every page links (no CDN, no external fonts)
ASSETS = ("report.css", "report.js")
ASSET_DIR = "assets"
#: written into every page's <meta name="generator">: a folder holding it is a report `--force` may replace
GENERATOR = "heaparchive report"


@lru_cache(maxsize=1)
def environment() -> jinja2.Environment:
    """Autoescaping HTML templates; an undefined name is an error, not an empty string."""
    env = jinja2.Environment(loader=jinja2.PackageLoader("heaparchive.report", "templates"),
                             autoescape=True, undefined=jinja2.StrictUndefined,
                             trim_blocks=True, lstrip_blocks=True, keep_trailing_newline=True)
    env.filters["value"] = pages.fmt_value
    env.globals["generator"] = GENERATOR
    return env


def render(template: str, path: Path, **context) -> Path:
    """Render one template to a UTF-8 file."""
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(environment().get_template(template).render(**context), encoding="utf-8")
    return path


def copy_assets(outdir: Path) -> list[Path]:
    """The stylesheet and script into OUTDIR/assets/."""
    target = outdir / ASSET_DIR
    target.mkdir(parents=True, exist_ok=True)
    out = []
    for name in ASSETS:
        with resources.as_file(resources.files("heaparchive.report") / "static" / name) as src:
            shutil.copyfile(src, target / name)
        out.append(target / name)
    return out
