"""A synthetic run's files in a folder, and when they may be replaced.

A folder of synthetic runs holds several stems side by side (the batch ingest reads it so),
so `synth` owns a stem's files, not the folder: `<stem>.manifest.json` lists each file it wrote
for that stem and its size. An existing stem is replaced only with `force`, and only when every
one of its files is listed there at its size; never in an archive's folder, never over a file
synth did not write (each refusal one line naming what is there).
"""

from __future__ import annotations

import json
from pathlib import Path

from ..errors import InputError
from ..outputs import archive_inside, folder_files

FORMAT = "heaparchive-synth-stem"


def manifest_path(out: Path, stem: str) -> Path:
    return out / f"{stem}.manifest.json"


def _sizes(paths: list[tuple[Path, str]]) -> dict[str, int]:
    """Each (path, name) -- a file, or a frame folder's files -- as name -> size."""
    sizes: dict[str, int] = {}
    for p, name in paths:
        if p.is_dir() and not p.is_symlink():
            sizes.update({f"{name}/{k}": n for k, n in folder_files(p).items()})
        elif p.exists() or p.is_symlink():
            sizes[name] = p.lstat().st_size
    return sizes


def manifest_bytes(stem: str, staged: list[tuple[Path, Path]], extra: dict[str, int]) -> bytes:
    """The manifest of a stem's files: those staged (temporary path, final path), with the sizes of
    `extra` files not written yet (name -> size)."""
    files = {**_sizes([(tmp, final.name) for tmp, final in staged]), **extra}
    doc = {"format": FORMAT, "stem": stem, "files": files}
    return (json.dumps(doc, indent=1, sort_keys=True) + "\n").encode()


def check_stem(out: Path, stem: str, paths: list[Path], *, force: bool) -> None:
    """Refuse to write `stem` into `out` over anything but, with `force`, its own earlier files."""
    if out.is_dir():
        archive = archive_inside(out) if (out / "icechunk").exists() or (out / "heaparchive.lock").exists() else None
        if archive:
            raise InputError(f"synth: {out} holds {archive}; choose another folder")
    there = _sizes([(p, p.name) for p in paths])
    mpath = manifest_path(out, stem)
    if not there and not mpath.exists():
        return
    names = ", ".join(sorted(there)[:3]) + (f" and {len(there) - 3} more" if len(there) > 3 else "")
    try:
        doc = json.loads(mpath.read_text(encoding="utf-8"))
        own = doc["files"] if doc.get("format") == FORMAT and doc.get("stem") == stem else None
    except (OSError, ValueError, KeyError, AttributeError):
        own = None
    if own is None:
        raise InputError(f"synth: {out} already holds {names or mpath.name} for stem {stem!r}, not written by synth "
                         f"(no {mpath.name} of its own); choose another --stem or folder")
    other = sorted(k for k, n in there.items() if own.get(k) != n)
    if other:
        raise InputError(f"synth: {out} holds {', '.join(other[:3])} for stem {stem!r}, not as synth wrote it; "
                         "choose another --stem or folder")
    if not force:
        raise InputError(f"synth: {out} already holds the synthetic run {stem!r} ({names}); pass --force to "
                         "replace it, or choose another --stem")
