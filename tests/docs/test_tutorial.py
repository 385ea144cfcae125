"""docs/tutorial.md, the tutorial notebook, run cell by cell in a fresh kernel on an archive it makes
in a temporary folder; its cells assert what they show, so a cell that fails fails this test."""

from __future__ import annotations

from pathlib import Path

import jupytext  # dev dependencies: make test installs them
import nbclient

NOTEBOOK = Path(__file__).resolve().parents[2] / "docs" / "tutorial.md"


def test_the_tutorial_runs(tmp_path, monkeypatch):
    monkeypatch.setenv("HEAPARCHIVE_TUTORIAL_DIR", str(tmp_path))
    monkeypatch.setenv("MPLBACKEND", "Agg")
    nb = jupytext.read(NOTEBOOK)
    assert sum(c.cell_type == "code" for c in nb.cells) >= 10
    nbclient.NotebookClient(nb, timeout=600, kernel_name="python3",
                            resources={"metadata": {"path": str(tmp_path)}}).execute()
    outputs = [o for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", [])]
    assert not [o for o in outputs if o.get("output_type") == "error"]
    assert (tmp_path / "fig5.png").is_file() and (tmp_path / "fixed-a-series.png").is_file()
    shown = "".join(str(o.get("data", {}).get("text/plain", "")) for o in outputs)
    assert "variable-c" in shown and "tutorial-v1" in shown
