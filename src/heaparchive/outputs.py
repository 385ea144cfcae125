"""What `--force` may replace: only a command's own earlier output, as its manifest lists it.

Each command that writes a folder marks it with a manifest listing every file it wrote and its
size: `export` its bundle's manifest.json, `report` and `figures` a `.heaparchive-output.json`
(`write_mark`). Before a command replaces a folder it reads that manifest (`check_outdir`):
the folder is replaced only when every file in it is listed there, at the listed size, and it
holds no archive, nor the current or home directory. Anything else (a foreign file, a file
changed since, another command's output, an archive) is refused in one line naming it, with
or without --force. A size check, not a hash: it is cheap on a bundle with raw videos, and a
file edited in place to the same size is the one change it misses.
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
from pathlib import Path
from typing import Callable

from .errors import InputError

MARK = ".heaparchive-output.json"
MARK_FORMAT = "heaparchive-output"

#: reads the files (relative path -> size) a folder's manifest lists; None: no manifest of that command
Lister = Callable[[Path], "dict[str, int] | None"]


def folder_files(root: Path) -> dict[str, int]:
    """Every file under `root` (symlinks as files, not followed) as relative path -> size."""
    out: dict[str, int] = {}
    for dirpath, dirnames, filenames in os.walk(root, followlinks=False):
        d = Path(dirpath)
        for name in filenames + [n for n in dirnames if (d / n).is_symlink()]:
            p = d / name
            out[p.relative_to(root).as_posix()] = p.lstat().st_size
    return out


def write_mark(folder: Path, command: str) -> None:
    """Mark `folder` (complete, before it is renamed into place) as `command`'s output."""
    files = {k: v for k, v in folder_files(folder).items() if k != MARK}
    doc = {"format": MARK_FORMAT, "command": command, "files": files}
    (folder / MARK).write_text(json.dumps(doc, indent=1, sort_keys=True) + "\n", encoding="utf-8")


def marked_files(command: str) -> Lister:
    """The lister of folders marked by `write_mark(folder, command)`."""

    def listed(folder: Path) -> dict[str, int] | None:
        try:
            doc = json.loads((folder / MARK).read_text(encoding="utf-8"))
        except (OSError, ValueError):
            return None
        if not isinstance(doc, dict) or doc.get("format") != MARK_FORMAT or doc.get("command") != command \
                or not isinstance(doc.get("files"), dict):
            return None
        return {**doc["files"], MARK: (folder / MARK).stat().st_size}

    return listed


def archive_inside(root: Path) -> str | None:
    """Where a heaparchive archive (or a bare icechunk repository) is, under or at `root`."""
    for dirpath, dirnames, filenames in os.walk(root, followlinks=False):
        d = Path(dirpath)
        if "heaparchive.lock" in filenames or ("icechunk" in dirnames and (d / "icechunk" / "refs").is_dir()) \
                or ("refs" in dirnames and "snapshots" in dirnames):
            rel = d.relative_to(root).as_posix()
            return "a heaparchive archive" if rel == "." else f"a heaparchive archive ({rel}/)"
    return None


def _names(paths: list[str], what: str) -> str:
    paths = sorted(paths)
    more = f" and {len(paths) - 3} more" if len(paths) > 3 else ""
    return f"{', '.join(paths[:3])}{more} {what}"


def foreign(outdir: Path, command: str, listed: Lister) -> str | None:
    """What in `outdir` is not `command`'s own earlier output (None: all of it is)."""
    archive = archive_inside(outdir)
    if archive:
        return archive
    for what, p in (("the current directory", Path.cwd()), ("your home directory", Path.home())):
        try:
            p.resolve().relative_to(outdir.resolve())
            return what
        except ValueError:
            pass
    own = listed(outdir)
    if own is None:
        there = sorted(folder_files(outdir))
        return _names(there, f"(no manifest of an earlier {command})") if there else "empty folders"
    files = folder_files(outdir)
    extra = [p for p in files if p not in own]
    if extra:
        return _names(extra, f"that no earlier {command} wrote")
    changed = [p for p, n in files.items() if own.get(p) != n]
    if changed:
        return _names(changed, f"changed since the {command} wrote it")
    return None


def check_outdir(outdir: Path, command: str, *, force: bool, listed: Lister) -> None:
    """Refuse a file; a non-empty folder unless `force` and it holds only `command`'s own earlier
    output; and, even with `force`, a folder holding an archive or anything else (one line naming it)."""
    if outdir.is_symlink() or (outdir.exists() and not outdir.is_dir()):
        raise InputError(f"{command}: {outdir} exists and is not a folder")
    if not outdir.exists() or not any(outdir.iterdir()):
        return
    other = foreign(outdir, command, listed)
    if other is not None:
        raise InputError(f"{command}: refusing to {'replace' if force else 'write into'} {outdir}: it holds "
                         f"{other}; choose another folder")
    if not force:
        raise InputError(f"{command}: {outdir} holds an earlier {command} (pass --force to replace it)")


def place_outdir(tmp: Path, outdir: Path) -> None:
    """Move a finished output folder `tmp` to OUTDIR (replacing what check_outdir allowed); the one
    rename-into-place: an earlier OUTDIR is kept until the new one is there."""
    if outdir.is_dir():
        if not any(outdir.iterdir()):
            outdir.rmdir()
        else:
            old = Path(tempfile.mkdtemp(prefix=f".{outdir.name}.old-", dir=outdir.parent))
            old.rmdir()
            os.rename(outdir, old)
            try:
                os.rename(tmp, outdir)
            except BaseException:
                os.rename(old, outdir)
                raise
            shutil.rmtree(old, ignore_errors=True)
            return
    os.rename(tmp, outdir)
