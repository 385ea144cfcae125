"""The allocator settings that keep the peak RSS flat (heaparchive._malloc)."""

import subprocess
import sys

import pytest

from heaparchive import _malloc


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="glibc only")
def test_arena_limit_and_trim_apply_on_glibc():
    # in a fresh interpreter: the arena limit is process-wide
    code = "from heaparchive import _malloc; print(_malloc.limit_arenas(2), _malloc.trim())"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.split()
    assert out == ["True", "True"]


def test_without_glibc_both_are_no_ops(monkeypatch):
    monkeypatch.setattr(_malloc, "_LIBC", None)
    assert _malloc.limit_arenas() is False and _malloc.trim() is False
