"""The layout's rule: no module imports a private name (or a private module) of another package.

A `_`-prefixed name or module defined in package P may be imported by the modules of P and of
P's subpackages only (so `heaparchive._json` by every module, `measure._median` by `measure/`).
"""

from __future__ import annotations

import ast
from pathlib import Path

SRC = Path(__file__).resolve().parents[1] / "src"

#: (importer, imported) pairs allowed for now, with why
ALLOWED = {
    # the bench worker loads the compiled event field before its clock starts (bench/ is issue 27's)
    ("heaparchive.bench.worker", "heaparchive.analysis._field"),
}


def _module(path: Path) -> tuple[str, str]:
    """(dotted module name, its package) of a file under src/."""
    parts = list(path.relative_to(SRC).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
        return ".".join(parts), ".".join(parts)
    return ".".join(parts), ".".join(parts[:-1])


def _private_owner(dotted: str) -> str | None:
    """The package owning the first private component of `dotted` (None: nothing private)."""
    parts = dotted.split(".")
    for i, p in enumerate(parts):
        if p.startswith("_") and not p.startswith("__"):
            owner = parts[:i]  # a module's private name belongs to the module's package
            return ".".join(owner if (SRC.joinpath(*owner) / "__init__.py").is_file() else owner[:-1])
    return None


def _imports(tree: ast.AST, package: str):
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for a in node.names:
                yield a.name
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - (node.level - 1)] if node.level > 1 else base
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            yield mod
            for a in node.names:
                yield f"{mod}.{a.name}"


def test_no_private_name_of_another_package():
    bad = []
    for path in sorted((SRC / "heaparchive").rglob("*.py")):
        name, package = _module(path)
        for dotted in _imports(ast.parse(path.read_text()), package):
            if not dotted.startswith("heaparchive"):
                continue
            owner = _private_owner(dotted)
            inside = owner is not None and (package == owner or package.startswith(owner + "."))
            if owner is not None and not inside and (name, dotted) not in ALLOWED:
                bad.append(f"{name} imports {dotted}")
    assert not bad, "\n".join(bad)


def test_the_rule_sees_a_private_import():
    """The check itself: a private name of a sibling package is caught, one of the own package is not."""
    tree = ast.parse("from ..export.bundle import _place\nfrom .plots import _save\n")
    found = [d for d in _imports(tree, "heaparchive.figures") if _private_owner(d)]
    assert found == ["heaparchive.export.bundle._place", "heaparchive.figures.plots._save"]
    assert _private_owner("heaparchive.export.bundle._place") == "heaparchive.export"
    assert _private_owner("heaparchive.measure._median.median_image") == "heaparchive.measure"
