"""Small test inputs that do not need the synthetic scene generator."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np

META = {
    "run_id": "tiny-run",
    "date": "2026-03-14",
    "operator": "test",
    "material": {"name": "test sand", "grain_diameter_mm": 0.1},
    "cell": {"width_mm": 12.0, "length_cm": 28.0, "closed_wall": "left"},
    "camera": {"px_per_cm": 10.0, "floor_row_px": 100, "wall_col_px": 5},
    "feed": {"mode": "fixed", "h_cm": 1.5},
}

RIG = "t_s,event,container_cm\n# a comment\n0.0,position,1.65\n0.1,position,1.65\n0.5,motor_step,1.95\n"


def write_video(path: Path, n: int = 20, size=(320, 120), fourcc: str = "MJPG", fps: float = 30.0, seed: int = 0) -> Path:
    rng = np.random.default_rng(seed)
    w = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*fourcc), fps, size, False)
    for i in range(n):
        img = rng.integers(0, 40, size=(size[1], size[0]), dtype=np.uint8)
        img[size[1] - 10 - i:, : 20 + 3 * i] = 200
        w.write(img)
    w.release()
    return path


def write_meta(path: Path, **changes) -> Path:
    meta = json.loads(json.dumps(META))
    for dotted, value in changes.items():
        keys = dotted.split("__")
        d = meta
        for k in keys[:-1]:
            d = d[k]
        if value is ...:
            del d[keys[-1]]
        else:
            d[keys[-1]] = value
    path.write_text(json.dumps(meta))
    return path


def write_frames(folder: Path, n: int = 5, size=(64, 48), odd: int | None = None) -> Path:
    folder.mkdir()
    for i in range(n):
        s = (size[1] + 4, size[0]) if i == odd else (size[1], size[0])
        cv2.imwrite(str(folder / f"frame_{i:04d}.png"), np.full(s, 10 * i, np.uint8))
    return folder


def one_error_line(res, match: str) -> str:
    """A refused CLI call: exit 1, exactly one stderr line containing `match`, no traceback."""
    assert res.exit_code == 1, res.output
    lines = [ln for ln in res.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1, lines
    assert match in lines[0], lines[0]
    assert "Traceback" not in res.output
    return lines[0]


def in_ci() -> bool:
    """Set by .ci/run (HEAPARCHIVE_CI=1) or a CI service (CI=1): outside programs must be there."""
    import os

    return any(os.environ.get(k, "").lower() not in ("", "0", "false") for k in ("HEAPARCHIVE_CI", "CI"))


def need_program(name: str, why: str) -> str:
    """The path of program `name`; skip the test (saying why) when it is missing, fail in CI."""
    import shutil

    import pytest

    path = shutil.which(name)
    if path is None:
        msg = f"{name} not installed ({why}); .ci/run installs it"
        if in_ci():
            pytest.fail(msg + ", but it is missing in CI")
        pytest.skip(msg)
    return path
