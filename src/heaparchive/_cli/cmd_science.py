"""Science commands: synth, compare, plot, export, verify, bench (registered as they land)."""

from __future__ import annotations

from .app import app  # noqa: F401
