"""`heaparchive verify OUTDIR`: is the bundle exactly what its manifest says?

Checks, in this order, and stops at the first problem (raised as BundleError,
one line): OUTDIR is a folder with a readable manifest.json of this format;
every listed path is a safe relative path inside OUTDIR naming a regular file
(no symlink) of the listed size and sha256; and no file other than
manifest.json is there that the manifest does not list.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

from ..errors import HeapArchiveError, InputError
from .bundle import MANIFEST, MANIFEST_FORMAT, list_files, sha256_file
from .names import check_relative


class BundleError(HeapArchiveError, ValueError):
    """A bundle that does not match its manifest (missing, changed or extra file)."""


@dataclass
class VerifyResult:
    outdir: Path
    n_files: int
    n_bytes: int
    snapshot: str | None
    runs: list[str]

    def to_dict(self) -> dict:
        return {"ok": True, "outdir": str(self.outdir), "files": self.n_files, "bytes": self.n_bytes,
                "snapshot": self.snapshot, "runs": self.runs}


def _load_manifest(outdir: Path) -> dict:
    if not outdir.is_dir():
        raise BundleError(f"verify: {outdir} is not a folder")
    path = outdir / MANIFEST
    if path.is_symlink() or not path.is_file():
        raise BundleError(f"verify: {outdir} has no {MANIFEST} (not an export bundle)")
    try:
        m = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as e:
        raise BundleError(f"verify: {MANIFEST} cannot be read: {e}") from None
    if not isinstance(m, dict) or m.get("format") != MANIFEST_FORMAT or not isinstance(m.get("files"), list):
        raise BundleError(f"verify: {MANIFEST} is not a heaparchive export manifest")
    for i, e in enumerate(m["files"]):
        if not (isinstance(e, dict) and isinstance(e.get("path"), str) and isinstance(e.get("size"), int)
                and isinstance(e.get("sha256"), str)):
            raise BundleError(f"verify: {MANIFEST}: entry {i} of files is malformed")
    return m


def verify_bundle(outdir: str | Path) -> VerifyResult:
    """Re-check every file of a bundle against its manifest; raise BundleError on the first problem."""
    outdir = Path(outdir)
    m = _load_manifest(outdir)
    listed: set[str] = set()
    total = 0
    root = outdir.resolve()
    for e in m["files"]:
        rel = e["path"]
        try:
            check_relative(rel)
        except InputError as err:
            raise BundleError(f"verify: {err}") from None
        if rel in listed or rel == MANIFEST:
            raise BundleError(f"verify: {MANIFEST} lists {rel} twice")
        listed.add(rel)
        p = outdir / rel
        if p.is_symlink() or any(q.is_symlink() for q in p.parents if q != outdir and _under(q, outdir)):
            raise BundleError(f"verify: {rel} is a symbolic link")
        if not p.exists():
            raise BundleError(f"verify: missing file {rel}")
        try:
            p.resolve().relative_to(root)
        except ValueError:
            raise BundleError(f"verify: {rel} points outside {outdir}") from None
        if not p.is_file():
            raise BundleError(f"verify: {rel} is not a regular file")
        size = p.stat().st_size
        if size != e["size"]:
            raise BundleError(f"verify: {rel} has {size} bytes, the manifest says {e['size']}")
        if sha256_file(p) != e["sha256"]:
            raise BundleError(f"verify: {rel} has changed (sha256 differs from the manifest)")
        total += size
    for rel in list_files(outdir):
        if rel != MANIFEST and rel not in listed:
            raise BundleError(f"verify: unexpected file {rel} (not in the manifest)")
    total += (outdir / MANIFEST).stat().st_size
    return VerifyResult(outdir, len(listed) + 1, total, (m.get("archive") or {}).get("snapshot"),
                        [r.get("run_id") for r in m.get("runs") or [] if isinstance(r, dict)])


def _under(p: Path, root: Path) -> bool:
    try:
        p.relative_to(root)
        return True
    except ValueError:
        return False
