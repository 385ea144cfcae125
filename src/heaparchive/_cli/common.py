"""Shared CLI pieces: options, output, and turning errors into one line + exit code."""

from __future__ import annotations

import contextlib
import functools
import sys
import traceback
from typing import Annotated, Any, Callable, Optional

import typer

from ..errors import HeapArchiveError

ArchiveOpt = Annotated[Optional[str], typer.Option("--archive", help="Archive folder or s3://bucket/prefix "
                                                   "(default: $HEAPARCHIVE_ARCHIVE, else ./heap-archive).",
                                                   show_default=False)]
JsonOpt = Annotated[bool, typer.Option("--json", help="Machine-readable output on stdout.")]
AtOpt = Annotated[Optional[str], typer.Option("--at", help="Version to read: tag, branch or snapshot id (default: latest).")]
DebugOpt = Annotated[bool, typer.Option("--debug", help="Show the traceback of an error.")]

#: the local Dask schedulers `--scheduler` takes besides a distributed scheduler's address
LOCAL_SCHEDULERS = ("threads", "processes", "sync")


def check_scheduler_name(value: Optional[str]) -> Optional[str]:
    """--scheduler at parse time: a wrong name is wrong usage (exit 2, the choices), before any run starts."""
    if value is None or value in LOCAL_SCHEDULERS or "://" in value:
        return value
    raise typer.BadParameter(f"{value!r} is not one of {', '.join(LOCAL_SCHEDULERS)}, "
                             "nor a distributed scheduler's address such as tcp://HOST:PORT")


SchedulerOpt = Annotated[Optional[str], typer.Option(
    "--scheduler", callback=check_scheduler_name, metavar="[threads|processes|sync|tcp://HOST:PORT]",
    help="Dask scheduler: threads, processes, sync, or a distributed scheduler address tcp://HOST:PORT "
         "(default: the local thread pool of --workers).")]

STATE = {"debug": False}


def emit_json(obj: Any) -> None:
    from .._json import dumps  # numpy: not needed to start the CLI

    sys.stdout.write(dumps(obj, indent=2) + "\n")




@contextlib.contextmanager
def steps(label: str, json_out: bool):
    """The progress callable of a long command's steps on stderr (none with --json: its output is for a program)."""
    from .._progress import StepPrinter, noop

    if json_out:
        yield noop
        return
    printer = StepPrinter(label)
    try:
        yield printer
    finally:
        printer.close()


def fail(message: str, code: int = 1) -> None:
    typer.echo(f"error: {message}", err=True)
    raise typer.Exit(code)


def guarded(fn: Callable) -> Callable:
    """Run a command; a HeapArchiveError becomes one line on stderr and exit 1."""

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        debug = kwargs.get("debug", False) or STATE["debug"]
        try:
            return fn(*args, **kwargs)
        except typer.Exit:
            raise
        except HeapArchiveError as e:
            if debug:
                traceback.print_exc()
            fail(str(e) or type(e).__name__)
        except KeyboardInterrupt:
            fail("interrupted; the archive is unchanged by the unfinished step", 130)
        except Exception as e:
            from ..archive.space import is_out_of_space, store_key

            if not is_out_of_space(e):
                raise
            if debug:
                traceback.print_exc()
            target = getattr(e, "filename", None) or store_key(e) or "its output"
            fail(f"{fn.__name__}: out of space while writing {target}: free some room and run it again")

    return wrapper


def fmt(v: Any, nd: int = 2) -> str:
    if v is None:
        return "-"
    if isinstance(v, float):
        return f"{v:.{nd}f}"
    return str(v)


def table(rows: list[dict], cols: list[tuple[str, str, int]]) -> str:
    """Fixed-width text table. cols: (key, header, decimals)."""
    cells = [[h for _, h, _ in cols]] + [[fmt(r.get(k), nd) for k, _, nd in cols] for r in rows]
    widths = [max(len(c[i]) for c in cells) for i in range(len(cols))]
    lines = ["  ".join(c.ljust(w) for c, w in zip(row, widths)).rstrip() for row in cells]
    lines.insert(1, "  ".join("-" * w for w in widths))
    return "\n".join(lines)
