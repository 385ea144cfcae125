"""Progress of a long command's steps on stderr: one self-overwriting line on a terminal, one line per
step otherwise (a log, cron, CI), each with the time since the command started.

Library functions take a `progress(what)` callable and know nothing of terminals; the CLI passes this.
"""

from __future__ import annotations

import sys
import time
from typing import Callable, TextIO

#: what a library function is given: called with a short description of the step it starts
ProgressFn = Callable[[str], None]


class StepPrinter:
    """`printer("run pages 3/12")` says that step has started; `close()` ends the terminal line."""

    def __init__(self, label: str, stream: TextIO | None = None, tty: bool | None = None):
        self.label, self.stream = label, stream or sys.stderr
        self.tty = self.stream.isatty() if tty is None else tty
        self.t0 = time.monotonic()
        self.width = 0

    def __call__(self, what: str) -> None:
        text = f"{self.label}: {what}  [{time.monotonic() - self.t0:4.0f} s]"
        if self.tty:
            self.stream.write("\r" + text.ljust(self.width))
            self.width = len(text)
        else:
            self.stream.write(text + "\n")
        self.stream.flush()

    def close(self) -> None:
        if self.tty and self.width:
            self.stream.write("\n")
            self.stream.flush()
            self.width = 0


def noop(what: str) -> None:
    """No progress (the default of library functions)."""
