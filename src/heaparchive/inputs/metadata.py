"""Run metadata: parse a JSON file, validate it against schemas/, derive run_id.

Validation errors name the key ("camera.px_per_cm: ...") so a user can fix the
file without reading the schema. Unknown keys are kept untouched.
"""

from __future__ import annotations

import json
import math
import re
from functools import lru_cache
from pathlib import Path
from typing import Any

import jsonschema

from ..errors import MetadataError
from ..resources import schema_path

RUN_ID_RE = re.compile(r"^[A-Za-z0-9][A-Za-z0-9._-]{0,63}$")
#: Device names Windows reserves in every folder, in any case and with any extension
#: ("con", "NUL.txt", "com1.tar.gz"): a run id like this could never be an export's file name.
WINDOWS_RESERVED_RE = re.compile(r"^(con|prn|aux|nul|com[0-9]|lpt[0-9])(\..*)?$", re.I)


def reserved_run_id_reason(run_id: str) -> str | None:
    """Why `run_id` cannot name a file on every system, or None when it can."""
    if WINDOWS_RESERVED_RE.match(run_id):
        return (f"{run_id!r} is a reserved device name on Windows (CON, PRN, AUX, NUL, COM0-9, LPT0-9, in any case, "
                "also with an extension), so no export could write its files; choose another run_id")
    return None


@lru_cache(maxsize=None)
def _validator(name: str) -> jsonschema.Draft202012Validator:
    schema = json.loads(schema_path(name).read_text())
    return jsonschema.Draft202012Validator(schema, format_checker=jsonschema.Draft202012Validator.FORMAT_CHECKER)


def _key_path(err: jsonschema.ValidationError) -> str:
    parts = [str(p) for p in err.absolute_path]
    if err.validator == "required":
        missing = re.findall(r"'([^']+)' is a required property", err.message)
        if missing:
            parts.append(missing[0])
    return ".".join(parts) or "(top level)"


def _describe(err: jsonschema.ValidationError) -> str:
    key = _key_path(err)
    if err.validator == "required":
        return f"missing required key {key}"
    if err.validator == "type":
        return f"{key}: expected {err.validator_value}, got {json.dumps(err.instance)}"
    if err.validator in ("minimum", "exclusiveMinimum", "maximum", "exclusiveMaximum"):
        bound = {"minimum": ">=", "exclusiveMinimum": ">", "maximum": "<=", "exclusiveMaximum": "<"}
        return f"{key}: expected a value {bound[err.validator]} {err.validator_value}, got {json.dumps(err.instance)}"
    if err.validator == "enum":
        return f"{key}: expected one of {err.validator_value}, got {json.dumps(err.instance)}"
    if err.validator in ("minItems", "maxItems") and isinstance(err.instance, list):
        bound = "at least" if err.validator == "minItems" else "at most"
        return f"{key}: expected {bound} {err.validator_value} items, got {len(err.instance)}"
    if err.validator == "pattern":
        return f"{key}: {json.dumps(err.instance)} does not match {err.validator_value}"
    return f"{key}: {err.message}"


def _reject_non_finite(obj: Any, path: str = "") -> None:
    if isinstance(obj, float) and not math.isfinite(obj):
        raise MetadataError(f"metadata: {path or '(top level)'}: expected a finite number, got {obj}")
    if isinstance(obj, dict):
        for k, v in obj.items():
            _reject_non_finite(v, f"{path}.{k}" if path else str(k))
    elif isinstance(obj, list):
        for i, v in enumerate(obj):
            _reject_non_finite(v, f"{path}.{i}")


def validate_metadata(meta: Any) -> dict:
    """Check `meta` against the run metadata schema; return it unchanged.

    Raises MetadataError naming the first offending key."""
    if not isinstance(meta, dict):
        raise MetadataError(f"metadata: expected a JSON object, got {type(meta).__name__}")
    _reject_non_finite(meta)
    why = reserved_run_id_reason(meta["run_id"]) if isinstance(meta.get("run_id"), str) else None
    if why is not None:
        raise MetadataError(f"metadata: run_id: {why}")
    errors = sorted(_validator("run_metadata").iter_errors(meta), key=lambda e: (len(list(e.absolute_path)), e.message))
    if errors:
        best = jsonschema.exceptions.best_match(errors)
        raise MetadataError(f"metadata: {_describe(best)}")
    from ..measure.perspective import cell_mapping

    cell_mapping(meta)  # camera.homography / camera.control_points against the corner and the scale
    return meta


def load_metadata(path: str | Path) -> dict:
    """Read and validate a metadata JSON file."""
    p = Path(path)
    if not p.is_file():
        raise MetadataError(f"metadata file not found: {p}")
    try:
        meta = json.loads(p.read_text(encoding="utf-8"))
    except UnicodeDecodeError:
        raise MetadataError(f"metadata {p.name}: not a UTF-8 text file") from None
    except json.JSONDecodeError as e:
        raise MetadataError(f"metadata {p.name}: not valid JSON ({e.msg} at line {e.lineno})") from None
    return validate_metadata(meta)


def check_against_video(meta: dict, width: int, height: int) -> None:
    """Refuse a camera calibration that points outside the video frame."""
    cam = meta["camera"]
    if cam["floor_row_px"] >= height:
        raise MetadataError(
            f"metadata: camera.floor_row_px: expected a row inside the {height}-pixel-high frame, got {cam['floor_row_px']}")
    if cam["wall_col_px"] >= width:
        raise MetadataError(
            f"metadata: camera.wall_col_px: expected a column inside the {width}-pixel-wide frame, got {cam['wall_col_px']}")


def derive_run_id(meta: dict, video_name: str, sha256: str) -> str:
    """The run id: `meta["run_id"]` when given, else date + video stem + hash prefix."""
    if meta.get("run_id"):
        return meta["run_id"]
    stem = re.sub(r"[^A-Za-z0-9._-]+", "-", Path(video_name).stem).strip("-._") or "run"
    rid = f"{meta['date']}-{stem}"[:55] + f"-{sha256[:8]}"
    if not RUN_ID_RE.match(rid):
        rid = f"run-{sha256[:16]}"
    return rid
