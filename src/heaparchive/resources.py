"""Where the shipped data files (schemas/, pipelines/) live.

In a wheel they are packaged under `heaparchive/_data/`; in a source checkout
(editable install) they sit at the repository root. Code asks here, never
builds these paths itself.
"""

from __future__ import annotations

from pathlib import Path

_PKG = Path(__file__).resolve().parent


def data_dir(name: str) -> Path:
    """Return the folder of shipped data `name` ("schemas" or "pipelines")."""
    for candidate in (_PKG / "_data" / name, _PKG.parents[1] / name):
        if candidate.is_dir():
            return candidate
    raise FileNotFoundError(f"heaparchive data folder {name!r} is missing from the installation")


def schema_path(name: str) -> Path:
    return data_dir("schemas") / f"{name}.schema.json"


def pipeline_path(name: str) -> Path:
    return data_dir("pipelines") / f"{name}.toml"
