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



def _version(value: bool) -> None:
    if value:
        from .. import __version__

        typer.echo(f"heaparchive {__version__}")
        raise typer.Exit()


@app.callback()
def _top(version: bool = typer.Option(False, "--version", callback=_version, is_eager=True,
                                      help="Print the version and exit.")) -> None:
    """Versioned archive and analysis of growing granular heaps (Hele-Shaw cell videos)."""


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

#: one line per command in the top-level help (click cuts a docstring at its first ". ", so "Figs. 1b" became
#: "The paper's Figs."; and it cuts long first sentences with "...")
SHORT_HELP = {
    "ingest": "Validate a run's inputs and store them in the archive.",
    "process": "Measure runs with a pipeline and commit the products.",
    "runs": "The catalog: one row per run.",
    "show": "One run's metadata, summary, quality and provenance.",
    "reprocess": "Bring every run up to date (the scheduled job).",
    "log": "History of the archive, newest first.",
    "tag": "Name a version (immutable).",
    "gc": "Expire old untagged snapshots and free their space.",
    "synth": "A synthetic run with known answers.",
    "compare": "Fixed-h transitions against variable-h predictions.",
    "plot": "A run's series or space-time figure; scaling; events.",
    "export": "A self-describing bundle for collaborators.",
    "verify": "Re-check a bundle against its manifest.",
    "bench": "Run time against error over synthetic scenes.",
    "calibrate": "Floor, closed wall and roll found in the image.",
    "events": "The avalanche / front catalog of one run.",
    "report": "A static, offline HTML report of a version.",
    "amend": "Correct a run's metadata or rig log (new version).",
    "figures": "The paper's figures (1b-5) from a version.",
    "check": "A scrub of the archive: inputs, products, catalog.",
    "study": "Validation studies against the truth of synthetic scenes.",
}
for _info in app.registered_commands:
    _info.short_help = _info.short_help or SHORT_HELP.get(_info.name or _info.callback.__name__)
for _group in app.registered_groups:
    _group.typer_instance.info.short_help = SHORT_HELP.get(_group.typer_instance.info.name)


def main() -> None:
    from .._malloc import limit_arenas

    limit_arenas()  # before any thread starts (see heaparchive._malloc)
    app()


if __name__ == "__main__":
    main()
