"""Run ids no export could write (Windows device names) are refused by the schema alone (what a
collaborator's JSON Schema validator says) and by the code, with the reason."""

from __future__ import annotations

import json

import jsonschema
import pytest

from heaparchive.errors import MetadataError
from heaparchive.inputs.metadata import validate_metadata
from heaparchive.resources import schema_path
from helpers import META

RESERVED = ["con", "CON", "Prn", "aux", "nul", "NUL.txt", "com1", "COM9.tar.gz", "lpt1", "LPT3.csv"]
FINE = ["console", "con-1", "nul2", "com10", "lpt", "my.con", "auxiliary", "2026-03-14-F268-h15"]


def _schema_ok(run_id: str) -> bool:
    schema = json.loads(schema_path("run_metadata").read_text())
    return jsonschema.Draft202012Validator(schema).is_valid({**META, "run_id": run_id})


@pytest.mark.parametrize("rid", RESERVED)
def test_reserved_refused(rid):
    assert not _schema_ok(rid)
    with pytest.raises(MetadataError, match=f"run_id: '{rid}' is a reserved device name on Windows"):
        validate_metadata({**META, "run_id": rid})


@pytest.mark.parametrize("rid", FINE)
def test_others_accepted(rid):
    assert _schema_ok(rid)
    assert validate_metadata({**META, "run_id": rid})["run_id"] == rid
