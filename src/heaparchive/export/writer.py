"""What an export format is: a writer of one Dataset to one file (or folder), for
the runs and for the summary, and the words the bundle's README and the CLI use."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable


@dataclass(frozen=True)
class Writer:
    name: str                                # the --format value
    suffix: str                              # of each run's file and of the summary: ".nc"
    write_run: Callable[[Any, Path], Any]    # (run Dataset, path) -> files written
    write_summary: Callable[[Any, Path], Any]
    description: str                         # the README's paragraph on the run files
    label: str = ""                          # in the --format help (default: the name)
    folder: bool = False                     # the file is a folder (a store)
    sidecars: tuple[str, ...] = ()           # suffixes of the files written beside each run's file

    def run_files(self, run_id: str) -> list[str]:
        """The bundle paths one run is written to (a folder with a trailing '/')."""
        return [f"runs/{run_id}{self.suffix}{'/' if self.folder else ''}"] + \
            [f"runs/{run_id}{s}" for s in self.sidecars]

    @property
    def summary_name(self) -> str:
        return f"summary{self.suffix}{'/' if self.folder else ''}"
