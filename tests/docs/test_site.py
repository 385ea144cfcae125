"""The documentation site: `mkdocs build --strict` (a broken link between pages, a page left out of
the navigation or a docstring the reference cannot render fails), and every public name of the API
documented."""

from __future__ import annotations

import inspect
import subprocess
import sys
from pathlib import Path

import heaparchive as ha

ROOT = Path(__file__).resolve().parents[2]


def test_the_site_builds_strict(tmp_path):
    res = subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "-q", "-f", str(ROOT / "mkdocs.yml"),
                          "-d", str(tmp_path / "site")], capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stdout + res.stderr
    api = (tmp_path / "site" / "api.html").read_text()
    for name in ("heaparchive.api.archive.open_archive", "heaparchive.api.run.Run.series",
                 "heaparchive.api.comparison.Comparison.plot", "heaparchive.errors.ReadOnlyError"):
        assert f'id="{name}"' in api, name
    assert (tmp_path / "site" / "tutorial.html").is_file()


def _undocumented(obj, prefix: str) -> list[str]:
    out = [] if inspect.getdoc(obj) else [prefix]
    if inspect.isclass(obj):
        for name, member in vars(obj).items():
            if name.startswith("_"):
                continue
            target = member.fget if isinstance(member, property) else getattr(member, "func", member)
            if callable(target) and not (target.__doc__ or "").strip():
                out.append(f"{prefix}.{name}")
    return out


def test_every_public_name_is_documented():
    missing = []
    for name in ha.__all__:
        if name != "__version__":
            missing += _undocumented(getattr(ha, name), f"heaparchive.{name}")
    assert not missing, missing
    assert "Run" in ha.__all__ and "open_archive" in ha.__all__
