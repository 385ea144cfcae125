"""File names inside a bundle: nothing from the archive may escape OUTDIR.

Run ids become file names only when they match the contract's run-id pattern
(letters, digits, `.`, `_`, `-`, starting with a letter or digit: no `/`, no
`..`, no leading dot). Raw file names (as ingested) must be plain names of one
path component. Paths listed in a manifest must be relative, `/`-separated,
without `.`/`..` parts.
"""

from __future__ import annotations

import re
from pathlib import PurePosixPath

from ..errors import InputError
from ..inputs.metadata import RUN_ID_RE, WINDOWS_RESERVED_RE as _WINDOWS_RESERVED, reserved_run_id_reason

_BAD_CHARS = re.compile(r"[\x00-\x1f\x7f/\\:]")


def run_id_problem(run_id) -> str | None:
    """Why `run_id` cannot be a file name in a bundle, or None."""
    if not isinstance(run_id, str) or not RUN_ID_RE.match(run_id):
        return (f"run id {run_id!r} cannot be used as a file name "
                "(letters, digits, . _ - only, starting with a letter or digit)")
    why = reserved_run_id_reason(run_id)
    return None if why is None else f"run id {why.replace('; choose another run_id', '')}"


def check_run_id(run_id: str) -> str:
    why = run_id_problem(run_id)
    if why is not None:
        raise InputError(f"export: {why}")
    return run_id


def check_file_name(name, what: str = "file name") -> str:
    """A single, harmless path component, or InputError."""
    if not isinstance(name, str) or not name or name in (".", "..") or name.startswith(".") \
            or _BAD_CHARS.search(name) or len(name.encode()) > 255 or name != name.strip() \
            or _WINDOWS_RESERVED.match(name):
        raise InputError(f"export: {what} {name!r} is not a safe file name")
    return name


def check_relative(path: str) -> PurePosixPath:
    """A manifest path: relative, '/'-separated, no empty/'.'/'..' parts, no backslash."""
    p = PurePosixPath(path)
    if not path or path.startswith("/") or "\\" in path or "\x00" in path \
            or any(part in ("", ".", "..") for part in path.split("/")):
        raise InputError(f"manifest path {path!r} is not a safe relative path")
    return p

