"""Pipeline specs: TOML files in pipelines/ (or a user's file), validated, hashed.

A spec is a frozen dataclass: its `decode` and `products` steps are frozen
dataclasses, its `measure` and `transition` steps plain tables, checked and
normalised by `MeasureParams` / `TransitionParams`. Its sha256 is taken over the canonical JSON
of the *normalised* spec (every default filled in), so comments, key order and
spelled-out defaults do not change it, while any real parameter change does.
Each step's part is hashed separately too: that is what lets reprocessing redo
only the steps a change touches.
"""

from __future__ import annotations

import json
import tomllib
from dataclasses import asdict, dataclass, field
from pathlib import Path

import jsonschema

from .._hashing import canonical_sha256, floats_by_type
from .._tables import dataclass_from_dict
from ..errors import SpecError
from ..resources import data_dir, pipeline_path, schema_path


@dataclass(frozen=True)
class DecodeStep:
    """How frames are read. The skip strategies trade nothing (roi_only,
    stop_at_open_end) or a small, measured error (coarse_stride) for speed."""

    stride: int = 1                 # analyse every stride-th frame
    chunk_frames: int = 256         # frames per Dask task
    background_s: float = 0.5       # video time at the start that models the empty cell
    roi_only: bool = True           # crop each decoded frame to the cell ROI before anything else
    skip_before_t0: bool = True     # coarse look at the frames before the first grains, not a full pass
    stop_at_open_end: bool = True   # stop decoding once the toe has reached the open end
    coarse_stride: int = 0          # >0: coarse pass at this stride, full rate only around t0 and the transition
    fine_window_s: float = 1.5      # half-width of each full-rate window of the coarse-to-fine pass


@dataclass(frozen=True)
class ProductsStep:
    surface: bool = True
    wall_line: bool = True


@dataclass(frozen=True)
class PipelineSpec:
    name: str
    description: str = ""
    decode: DecodeStep = field(default_factory=DecodeStep)
    measure: dict = field(default_factory=dict)      # normalised MeasureParams.to_dict()
    transition: dict = field(default_factory=dict)   # normalised TransitionParams.to_dict()
    products: ProductsStep = field(default_factory=ProductsStep)
    source: str = ""

    def to_dict(self) -> dict:
        return {"name": self.name, "decode": asdict(self.decode), "measure": dict(self.measure),
                "transition": dict(self.transition), "products": asdict(self.products)}

    @property
    def sha256(self) -> str:
        return canonical_sha256(self.to_dict())

    def step_sha256(self) -> dict[str, str]:
        """Hash of each step's own parameters (name and description excluded)."""
        d = self.to_dict()
        return {step: canonical_sha256(d[step]) for step in ("decode", "measure", "transition", "products")}

    def measure_params(self):
        from ..measure import MeasureParams

        return MeasureParams.from_dict(self.measure)

    def transition_params(self):
        from ..analysis.transition import TransitionParams

        return TransitionParams.from_dict(self.transition)


def _sub(cls, d: dict, section: str):
    return dataclass_from_dict(
        cls, d, values=floats_by_type,
        unknown=lambda bad, _known: SpecError(f"pipeline: [{section}] has unknown key(s) {', '.join(bad)}"))


def _normalise_params(section: str, d: dict) -> dict:
    try:
        if section == "measure":
            from ..measure import MeasureParams as P
        else:
            from ..analysis.transition import TransitionParams as P
        return floats_by_type(P, P.from_dict(d).to_dict())
    except SpecError:
        raise
    except (TypeError, ValueError, KeyError) as e:
        raise SpecError(f"pipeline: [{section}]: {e}") from None


def parse_spec(data: dict, source: str = "") -> PipelineSpec:
    """Validate a spec dict (as read from TOML) and normalise it."""
    schema = json.loads(schema_path("pipeline").read_text())
    errors = sorted(jsonschema.Draft202012Validator(schema).iter_errors(data), key=lambda e: list(e.absolute_path))
    if errors:
        e = jsonschema.exceptions.best_match(errors)
        where = ".".join(str(p) for p in e.absolute_path) or "(top level)"
        raise SpecError(f"pipeline {source or data.get('name', '')}: {where}: {e.message}")
    return PipelineSpec(
        name=data["name"], description=data.get("description", ""),
        decode=_sub(DecodeStep, data.get("decode", {}), "decode"),
        measure=_normalise_params("measure", data.get("measure", {})),
        transition=_normalise_params("transition", data.get("transition", {})),
        products=_sub(ProductsStep, data.get("products", {}), "products"),
        source=source,
    )


def available() -> list[str]:
    return sorted(p.stem for p in data_dir("pipelines").glob("*.toml"))


def load_spec(name_or_file: str | Path = "standard") -> PipelineSpec:
    """A shipped pipeline by name ("standard", "quick") or a TOML file path."""
    s = str(name_or_file)
    p = Path(s)
    if not (s.endswith(".toml") or p.is_file()):
        p = pipeline_path(s)
        if not p.is_file():
            raise SpecError(f"pipeline: no pipeline named {s!r} (available: {', '.join(available())}; or give a .toml file)")
    elif not p.is_file():
        raise SpecError(f"pipeline: file not found: {p}")
    try:
        data = tomllib.loads(p.read_text(encoding="utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as e:
        raise SpecError(f"pipeline {p.name}: not valid TOML ({e})") from None
    return parse_spec(data, source=str(p))
