"""Naming and forgetting versions: `tag` (an immutable name for a snapshot) and `gc` (untagged
snapshots older than a cutoff expired, their chunks deleted). Both are one change of the
repository's refs, made or refused whole (`archive/repo.py`)."""

from __future__ import annotations

import datetime as dt
import re

from ..errors import InputError

__all__ = ["TAG_RE", "check_tag_name", "gc", "tag"]

#: a tag name: letters, digits, . _ -; starting with a letter or digit; at most 128 characters
TAG_RE = re.compile(r"^[A-Za-z0-9][A-Za-z0-9._-]{0,127}$")


def check_tag_name(name: str) -> str:
    """`name` when it can be a tag, else InputError naming the rule."""
    if not isinstance(name, str) or not TAG_RE.match(name):
        raise InputError(f"tag: {name!r} is not a valid name (letters, digits, . _ -; starting with a letter or digit)")
    return name


def tag(repo, name: str, at: str | None = None) -> str:
    """Tag version `at` (default: the latest) of `repo` (an `archive.repo.Archive`) as `name`; its snapshot id."""
    return repo.create_tag(check_tag_name(name), at)


def gc(repo, older_than_days: float, *, dry_run: bool, now: dt.datetime) -> dict:
    """Expire the untagged snapshots of `repo` older than `older_than_days` before `now` and collect
    their garbage (`dry_run`: only say what would go). Tagged versions are never touched."""
    if not older_than_days >= 0:
        raise InputError(f"gc: older_than_days must be >= 0, got {older_than_days!r}")
    return repo.expire_and_gc(now - dt.timedelta(days=older_than_days), dry_run=dry_run)
