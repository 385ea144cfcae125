"""Headless Chromium for the report tests: load a page (its DOM after the scripts ran, and every
console message), take a screenshot. Debian's `chromium`, installed by .ci/run."""

from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path

import pytest

FLAGS = ("--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
         "--disable-component-update", "--disable-sync", "--no-first-run", "--hide-scrollbars")
TIMEOUT_S = 120


def chromium() -> str:
    """The browser's path; skip when it is missing, but fail in CI, where .ci/run installs it."""
    for name in ("chromium", "chromium-browser"):
        exe = shutil.which(name)
        if exe:
            return exe
    why = "chromium is not installed (apt-get install -y chromium): the report's browser test needs it"
    if os.environ.get("HEAPARCHIVE_CI") == "1" or os.environ.get("CI"):
        pytest.fail(why + "; .ci/run should have installed it")
    pytest.skip(why)


def _run(exe: str, profile: Path, *args: str) -> subprocess.CompletedProcess:
    cmd = [exe, *FLAGS, f"--user-data-dir={profile}", "--enable-logging=stderr", "--v=0", *args]
    res = subprocess.run(cmd, capture_output=True, text=True, timeout=TIMEOUT_S)
    assert res.returncode == 0, f"chromium exit {res.returncode}: {res.stderr[-2000:]}"
    return res


def console_lines(stderr: str) -> list[str]:
    """The page's console messages (Chromium logs each, whatever its level, as `CONSOLE`)."""
    return [ln for ln in stderr.splitlines() if ":CONSOLE" in ln]


def load(exe: str, url: str, profile: Path) -> tuple[str, list[str]]:
    """(the DOM after the page's scripts ran, its console messages)."""
    res = _run(exe, profile, "--dump-dom", url)
    return res.stdout, console_lines(res.stderr)


def screenshot(exe: str, url: str, png: Path, profile: Path, size: str = "1200,900") -> list[str]:
    """Write a PNG of the page; its console messages."""
    res = _run(exe, profile, f"--window-size={size}", f"--screenshot={png}", url)
    assert png.is_file(), f"no screenshot written: {res.stderr[-2000:]}"
    return console_lines(res.stderr)


def distinct_colours(png: Path) -> int:
    import cv2
    import numpy as np

    img = cv2.imread(str(png), cv2.IMREAD_COLOR)
    assert img is not None, f"{png} is not a readable image"
    return len(np.unique(img.reshape(-1, 3), axis=0))
