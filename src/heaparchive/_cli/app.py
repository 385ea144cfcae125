"""The `heaparchive` command line: parse arguments, make one library call, print.

Each command lives in a module of this package that registers itself on `app`.
Start-up is kept short (docs/benchmarks.md, start-up): a command module imports
only typer at its top and the library inside the command's body, and help is
plain click text (`rich_markup_mode=None`: rich's help renderer alone took
about 0.1 s of CPU at every `--help`).
"""

from __future__ import annotations

import typer

app = typer.Typer(name="heaparchive", no_args_is_help=True, add_completion=False, pretty_exceptions_enable=False,
                  rich_markup_mode=None, help="Versioned archive and analysis of growing granular heaps (Hele-Shaw cell videos).")

from . import cmd_runs, cmd_versions, cmd_science  # noqa: E402,F401  (register commands)
from . import cmd_export  # noqa: E402,F401
from . import cmd_bench  # noqa: E402,F401
from . import cmd_study  # noqa: E402,F401
from . import cmd_calibrate  # noqa: E402,F401
from . import cmd_events  # noqa: E402,F401
from . import cmd_report  # noqa: E402,F401
from . import cmd_amend  # noqa: E402,F401
from . import cmd_figures  # noqa: E402,F401
from . import cmd_check  # noqa: E402,F401


def main() -> None:
    from .._malloc import limit_arenas

    limit_arenas()  # before any thread starts (see heaparchive._malloc)
    app()


if __name__ == "__main__":
    main()
