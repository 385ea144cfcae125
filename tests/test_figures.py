"""`heaparchive figures` on a small processed archive: every figure in PNG, PDF and
SVG, PNGs not blank at 300 dpi, suspect runs left out and listed, the refusal of a
non-empty OUTDIR (archive and folder unchanged)."""

from __future__ import annotations

import json

import numpy as np
import pytest
from matplotlib.image import imread
from typer.testing import CliRunner

from heaparchive._cli.app import app
from heaparchive.archive.repo import Archive
from heaparchive.figures.folder import make_figures, representative_run
from heaparchive.operations.ingest import ingest
from heaparchive.outputs import MARK
from heaparchive.pipeline.process import process
from heaparchive.pipeline.spec import load_spec
from heaparchive.synth import generate

from report.report_scenes import write_scene

SMALL = dict(width_px=320, height_px=240, fps=20, codec="mjpeg")
SCENES = {
    "fixed-h05": dict(mode="fixed", F_cm2_s=3.0, h_cm=0.5, duration_s=12, seed=1),
    "fixed-h1": dict(mode="fixed", F_cm2_s=3.0, h_cm=1.0, duration_s=16, seed=2),
    "fixed-h2": dict(mode="fixed", F_cm2_s=3.0, h_cm=2.0, duration_s=8, seed=3),
    "variable-h06": dict(meta_scale=1.05, mode="variable", F_cm2_s=3.0, h0_cm=6.0, duration_s=10, seed=4),
}
STEMS = ("fig1b-spacetime", "fig2-series", "fig3-collapse", "fig4a-scaling", "fig4b-tc-h", "fig5-compare",
         "events-stats")


@pytest.fixture(scope="module")
def archive(tmp_path_factory):
    d = tmp_path_factory.mktemp("figures-archive")
    for rid, p in SCENES.items():
        res = write_scene(generate, d / "scenes", rid, SMALL, p)
        ingest(d / "arch", res.video, res.meta, res.rig_log)
    reports = process(d / "arch", list(SCENES), load_spec("standard"))
    assert [r.status for r in reports] == ["processed"] * 4, [r.error for r in reports]
    return d / "arch"


@pytest.fixture(scope="module")
def figures(archive, tmp_path_factory):
    out = tmp_path_factory.mktemp("figs") / "figures"
    return out, make_figures(Archive.open(archive).read(), out, include_suspect=True)


def test_every_figure_in_three_formats(figures):
    out, files = figures
    names = {f.name for f in files}
    assert names == {f"{s}.{x}" for s in STEMS for x in ("png", "pdf", "svg")} | {"README.txt", MARK}
    assert sorted(p.name for p in out.iterdir()) == sorted(names)  # nothing else, no partial folder
    assert not [p for p in out.parent.iterdir() if p.name.startswith(".")]
    for s in STEMS:
        assert (out / f"{s}.pdf").read_bytes()[:5] == b"%PDF-"
        assert b"<svg" in (out / f"{s}.svg").read_bytes()[:2000]


def test_pngs_are_300_dpi_and_not_blank(figures):
    out, _ = figures
    for s in STEMS:
        img = imread(out / f"{s}.png")[..., :3]
        assert img.shape[0] >= 1400 and img.shape[1] >= 2000, (s, img.shape)  # >= 4.8 x 7 in at 300 dpi
        dark = np.mean(img.mean(axis=2) < 0.9)
        assert 0.01 < dark < 0.6, (s, dark)  # ink, but not a filled page
        assert np.std(img) > 0.05, s


def test_representative_run_is_closest_intermittent(archive):
    from heaparchive.archive.query import catalog

    rows = catalog(Archive.open(archive).read().root)
    # h 1.0 is nearer the paper's 1.5 cm than h 0.5; h 2 is continuous at 8 s
    assert representative_run(rows) == "fixed-h1"
    assert representative_run([dict(r, regime="continuous") for r in rows]) == rows[0]["run_id"]


def test_readme_lists_snapshot_files_and_suspect(archive, tmp_path):
    view = Archive.open(archive).read()
    out = tmp_path / "figs"
    make_figures(view, out)
    text = (out / "README.txt").read_text()
    assert view.snapshot in text
    for s in STEMS:
        assert f"{s}.{{png,pdf,svg}}" in text
    suspect = [r["run_id"] for r in json.loads(CliRunner().invoke(
        app, ["runs", "--archive", str(archive), "--json"]).stdout) if r.get("quality") == "suspect"]
    assert suspect, "the scene set should have one suspect run (variable-h06)"
    for rid in suspect:
        assert f"  {rid}:" in text.split("suspect runs left out:")[1]


def test_cli_refuses_non_empty_outdir(archive, tmp_path):
    out = tmp_path / "taken"
    out.mkdir()
    (out / "keep.txt").write_text("mine")
    before = Archive.open(archive).read().snapshot
    r = CliRunner().invoke(app, ["figures", str(out), "--archive", str(archive)])
    assert r.exit_code == 1
    msg = (r.stderr or r.output).strip()
    assert len(msg.splitlines()) == 1 and "it holds keep.txt (no manifest of an earlier figures)" in msg, msg
    assert [p.name for p in out.iterdir()] == ["keep.txt"] and (out / "keep.txt").read_text() == "mine"
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]
    assert Archive.open(archive).read().snapshot == before


def test_cli_writes_with_where(archive, tmp_path):
    out = tmp_path / "f"
    r = CliRunner().invoke(app, ["figures", str(out), "--archive", str(archive), "--where", 'mode == "fixed"',
                                 "--json"])
    assert r.exit_code == 0, r.output
    files = json.loads(r.stdout)["files"]
    assert len(files) == 3 * len(STEMS) + 2 and all((out / p.split("/")[-1]).exists() for p in files)
    assert "variable-h06" not in (out / "README.txt").read_text()


def test_force_replaces_only_earlier_figures(archive, figures, tmp_path):
    """--force over an earlier set of figures replaces it; over anything else (a foreign file beside
    the figures, a figure changed since, an archive) it refuses in one line and touches nothing."""
    import shutil

    def run(out, *extra):
        return CliRunner().invoke(app, ["figures", str(out), "--archive", str(archive), "--where",
                                        'run_id == "fixed-h1"', *extra])

    earlier, _ = figures
    mine = tmp_path / "mine"
    shutil.copytree(earlier, mine)
    r = run(mine)
    assert r.exit_code == 1 and "holds an earlier figures (pass --force" in r.stderr, r.output
    r = run(mine, "--force")
    assert r.exit_code == 0, r.output
    assert "fig5-compare.png" in {p.name for p in mine.iterdir()}
    (mine / "notes.txt").write_text("mine")
    r = run(mine, "--force")
    assert r.exit_code == 1 and "it holds notes.txt that no earlier figures wrote" in r.stderr, r.output
    (mine / "notes.txt").unlink()
    (mine / "README.txt").write_text("edited")
    r = run(mine, "--force")
    assert r.exit_code == 1 and "README.txt changed since the figures wrote it" in r.stderr, r.output
    r = run(archive.parent, "--force")
    assert r.exit_code == 1 and "a heaparchive archive (arch/)" in r.stderr, r.output
    assert (archive / "icechunk").is_dir()
