"""Rig log: parse CSV or JSON Lines into columns, refusing what cannot be trusted.

The log is the container (hopper) height against video time. It is stored
bit-exact as raw bytes and, parsed, as arrays; the parsed form is what the
pipeline reads.
"""

from __future__ import annotations

import csv
import io
import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import RigLogError

REQUIRED = ("t_s", "event", "container_cm")


@dataclass(frozen=True)
class RigLog:
    """Parsed rig log: numeric columns as float64 arrays, events as strings."""

    t_s: np.ndarray
    container_cm: np.ndarray
    event: tuple[str, ...]
    extra: dict[str, tuple[str, ...]] = field(default_factory=dict)

    def __len__(self) -> int:
        return len(self.t_s)

    def container_at(self, t_video_s: np.ndarray) -> np.ndarray:
        """Container height at the given video times (step-wise: last reading before t)."""
        idx = np.searchsorted(self.t_s, np.asarray(t_video_s, dtype=float), side="right") - 1
        return self.container_cm[np.clip(idx, 0, len(self.t_s) - 1)]


def _number(value: object, col: str, line: int) -> float:
    if isinstance(value, bool) or value is None:
        raise RigLogError(f"rig log line {line}: {col}: expected a number, got {json.dumps(value)}")
    try:
        x = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise RigLogError(f"rig log line {line}: {col}: expected a number, got {str(value)!r}") from None
    if not math.isfinite(x):
        raise RigLogError(f"rig log line {line}: {col}: expected a finite number, got {value}")
    return x


def _rows_csv(text: str) -> tuple[list[str], list[tuple[int, dict]]]:
    lines = [(i + 1, ln) for i, ln in enumerate(text.splitlines()) if ln.strip() and not ln.lstrip().startswith("#")]
    if not lines:
        raise RigLogError("rig log: no header line and no data")
    reader = csv.reader(io.StringIO("\n".join(ln for _, ln in lines)))
    rows = list(reader)
    header = [h.strip() for h in rows[0]]
    out = []
    for (lineno, _), row in zip(lines[1:], rows[1:]):
        if len(row) != len(header):
            raise RigLogError(f"rig log line {lineno}: expected {len(header)} fields, got {len(row)}")
        out.append((lineno, {h: v.strip() for h, v in zip(header, row)}))
    return header, out


def _rows_jsonl(text: str) -> tuple[list[str], list[tuple[int, dict]]]:
    header: list[str] = []
    out = []
    for i, ln in enumerate(text.splitlines()):
        if not ln.strip() or ln.lstrip().startswith("#"):
            continue
        try:
            obj = json.loads(ln)
        except json.JSONDecodeError as e:
            raise RigLogError(f"rig log line {i + 1}: not valid JSON ({e.msg})") from None
        if not isinstance(obj, dict):
            raise RigLogError(f"rig log line {i + 1}: expected a JSON object")
        for k in obj:
            if k not in header:
                header.append(k)
        out.append((i + 1, obj))
    return header, out


def parse_rig_log(data: bytes, name: str = "rig log") -> RigLog:
    """Parse rig-log bytes (CSV with header, or JSON Lines). Raises RigLogError."""
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError:
        raise RigLogError(f"{name}: not a UTF-8 text file") from None
    first = next((ln for ln in text.splitlines() if ln.strip() and not ln.lstrip().startswith("#")), "")
    header, rows = _rows_jsonl(text) if first.lstrip().startswith("{") else _rows_csv(text)
    missing = [c for c in REQUIRED if c not in header]
    if missing:
        raise RigLogError(f"rig log: missing column(s) {', '.join(missing)} (have: {', '.join(header) or 'none'})")
    if not rows:
        raise RigLogError("rig log: no data rows")
    t = np.empty(len(rows))
    c = np.empty(len(rows))
    events: list[str] = []
    extra_cols = [h for h in header if h not in REQUIRED]
    extra: dict[str, list[str]] = {h: [] for h in extra_cols}
    for k, (lineno, row) in enumerate(rows):
        for col in REQUIRED:
            if col not in row:
                raise RigLogError(f"rig log line {lineno}: missing {col}")
        t[k] = _number(row["t_s"], "t_s", lineno)
        c[k] = _number(row["container_cm"], "container_cm", lineno)
        if c[k] < 0:
            raise RigLogError(f"rig log line {lineno}: container_cm: expected a height >= 0, got {row['container_cm']}")
        ev = str(row["event"]).strip()
        if not ev:
            raise RigLogError(f"rig log line {lineno}: event: expected a word, got an empty field")
        events.append(ev)
        if k and t[k] < t[k - 1]:
            raise RigLogError(f"rig log line {lineno}: t_s decreases ({row['t_s']} after {t[k - 1]:g})")
        for h in extra_cols:
            v = row.get(h, "")
            extra[h].append(v if isinstance(v, str) else json.dumps(v))
    return RigLog(t_s=t, container_cm=c, event=tuple(events), extra={h: tuple(v) for h, v in extra.items()})


def load_rig_log(path: str | Path) -> tuple[RigLog, bytes]:
    """Read a rig log file; return the parsed log and its exact bytes."""
    p = Path(path)
    if not p.is_file():
        raise RigLogError(f"rig log file not found: {p}")
    data = p.read_bytes()
    return parse_rig_log(data, p.name), data
