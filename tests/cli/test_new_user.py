"""What a new user trips over (issue 30): wrong usage names the choices (exit 2), a mistyped run id or
--where gets a hint, outputs name what they count, and the habits of good tools (version, progress,
file modes, run ids printed)."""

from __future__ import annotations

import json
import os
import re
import stat
from io import StringIO

import pytest
from typer.testing import CliRunner

from heaparchive._cli.app import app
from heaparchive.archive.repo import Archive
from heaparchive.errors import InputError
from heaparchive.archive.query import compile_where
from helpers import one_error_line, write_meta

runner = CliRunner()


@pytest.fixture
def arch(tiny_archive):
    return tiny_archive


def _usage_error(res, *words: str) -> str:
    assert res.exit_code == 2, res.output
    for w in words:
        assert w in res.stderr, res.stderr
    return res.stderr


@pytest.mark.parametrize("args,words", [
    (["synth", "out", "--closed-wall", "top"], ["'top' is not one of", "'left'", "'right'"]),
    (["compare", "--uncertainty", "bootstrp"], ["'bootstrp' is not one of", "'bootstrap'"]),
    (["compare", "--flux-scaling", "flux"], ["'per-flux'", "'group'"]),
])
def test_wrong_choice_is_usage_with_the_choices(args, words, tmp_path):
    _usage_error(runner.invoke(app, args + ["--archive", str(tmp_path / "none")] if args[0] != "synth" else args),
                 *words)
    assert not (tmp_path / "out").exists()


def test_help_lists_the_choices():
    helps = {c: runner.invoke(app, [c, "--help"]).stdout for c in ("synth", "compare", "process", "reprocess")}
    assert "--closed-wall <left|right>" in helps["synth"]
    assert "<delta|bootstrap|none>" in helps["compare"] and "<per-flux|group>" in helps["compare"]
    for c in ("process", "reprocess"):
        assert "[threads|processes|sync|tcp://HOST:PORT]" in helps[c]


def test_synth_help_shows_every_default():
    text = runner.invoke(app, ["synth", "--help"], terminal_width=200).stdout
    options = re.split(r"\n  (?=--)", text.split("Options:", 1)[1])
    missing = [o.split()[0] for o in options
               if "[default:" not in o and "<" in o.split("\n")[0] and not o.startswith("--help")]
    assert missing == []
    assert re.search(r"--h <float>.*\[default: \(1\.5\)\]", text)


def test_scheduler_checked_before_any_run(arch):
    before = Archive.open(arch).head()
    res = runner.invoke(app, ["process", "--all", "--scheduler", "bogus", "--archive", str(arch)])
    _usage_error(res, "'bogus' is not one of threads, processes, sync")
    assert "tiny-run" not in res.stdout + res.stderr
    assert Archive.open(arch).head() == before


def test_process_run_and_all_refused(arch):
    _usage_error(runner.invoke(app, ["process", "tiny-run", "--all", "--archive", str(arch)]), "not both")


def test_mistyped_run_id_names_the_closest(arch):
    line = one_error_line(runner.invoke(app, ["show", "tiny-rn", "--archive", str(arch)]), "no run 'tiny-rn'")
    assert "did you mean 'tiny-run'?" in line
    line = one_error_line(runner.invoke(app, ["process", "tiny-rum", "--archive", str(arch)]), "no run 'tiny-rum'")
    assert "did you mean 'tiny-run'?" in line
    line = one_error_line(runner.invoke(app, ["show", "zzzz", "--archive", str(arch)]), "no run 'zzzz'")
    assert "heaparchive runs" in line


@pytest.mark.parametrize("expr,hint", [
    ('mode = "fixed"', "`==` for ="),
    ('mode == "fixed" && h_cm < 3', "`and` for &&"),
    ('mode == "fixed" || h_cm < 3', "`or` for ||"),
    ("mode == fixed", 'quote it: "fixed"'),
    ("h_xm < 3", "did you mean h_cm?"),
])
def test_where_hints(expr, hint):
    with pytest.raises(InputError, match=re.escape(hint)):
        compile_where(expr)


def test_where_slip_inside_quotes_is_not_one():
    with pytest.raises(InputError) as e:
        compile_where('material == "a=b" and')
    assert "`==` for =" not in str(e.value)


def test_where_text_ignores_case():
    row = {"material": "Glass Beads", "mode": "fixed", "quality_notes": ["stderr_large"], "date": "2026-03-01"}
    assert compile_where('material == "glass beads"')(row)
    assert not compile_where('material != "GLASS BEADS"')(row)
    assert compile_where('"STDERR_LARGE" in quality_notes')(row)
    assert compile_where('mode in ["FIXED", "variable"]')(row)
    assert compile_where('date >= "2026-01-01"')(row) and not compile_where('date < "2026-01-01"')(row)


def test_show_of_an_unprocessed_run(arch):
    res = runner.invoke(app, ["show", "tiny-run", "--archive", str(arch)])
    assert res.exit_code == 0, res.output
    assert "None" not in res.stdout
    assert "not processed" in res.stdout and "(nominal, from the metadata)" in res.stdout
    assert "frames in the video" in res.stdout


def test_archive_that_is_a_file(tmp_path):
    f = tmp_path / "README.md"
    f.write_text("x")
    one_error_line(runner.invoke(app, ["runs", "--archive", str(f)]), "is a file, not an archive folder")


def test_reingest_with_other_metadata_says_so(arch, tiny_run, tmp_path):
    video, meta, _ = tiny_run
    other = write_meta(tmp_path / "other.json", notes="corrected", camera__floor_row_px=101)
    before = Archive.open(arch).head()
    res = runner.invoke(app, ["ingest", str(video), "--meta", str(other), "--archive", str(arch)])
    assert res.exit_code == 0, res.output
    assert "already in the archive, nothing written" in res.stdout
    assert "camera.floor_row_px, notes differ" in res.stderr and f"amend tiny-run --meta {other}" in res.stderr
    assert "rig log" not in res.stderr  # nothing written: no word on the missing rig log
    assert Archive.open(arch).head() == before
    same = runner.invoke(app, ["ingest", str(video), "--meta", str(meta), "--archive", str(arch)])
    assert same.exit_code == 0 and "differ" not in same.stderr


def test_ingest_folder_names_each_source(tmp_path, tiny_run):
    video, meta, rig = tiny_run
    folder = tmp_path / "runs"
    folder.mkdir()
    for p, name in ((video, "a.avi"), (meta, "a.json"), (rig, "a.rig.csv")):
        (folder / name).write_bytes(p.read_bytes())
    res = runner.invoke(app, ["ingest", str(folder), "--archive", str(tmp_path / "arch2")])
    assert res.exit_code == 0, res.output
    assert "tiny-run: ingested <- a.avi" in res.stdout


def test_report_with_a_where_matching_nothing_refused(arch, tmp_path):
    out = tmp_path / "site"
    res = runner.invoke(app, ["report", str(out), "--where", 'material == "glass beads"', "--archive", str(arch)])
    one_error_line(res, "report: no run matches --where")
    assert not out.exists()


def test_version_and_top_level_help():
    from heaparchive import __version__

    res = runner.invoke(app, ["--version"])
    assert res.exit_code == 0 and res.stdout.strip() == f"heaparchive {__version__}"
    text = runner.invoke(app, ["--help"]).stdout
    commands = text.split("Commands:", 1)[1].strip().splitlines()
    assert commands and not [c for c in commands if c.rstrip().endswith((".", "...")) and "..." in c]
    assert "The paper's figures (1b-5)" in text


def test_synth_prints_the_run_id(tmp_path):
    res = runner.invoke(app, ["synth", str(tmp_path / "s"), "--stem", "t", "--width", "320", "--height", "240",
                              "--duration", "3", "--seed", "5"])
    assert res.exit_code == 0, res.output
    rid = re.search(r"^run_id\s+(\S+)", res.stdout, re.M).group(1)
    assert rid == json.loads((tmp_path / "s" / "t.json").read_text())["run_id"]
    assert rid.startswith("synth-fixed-F2.68-h1.5-s5")


def test_staging_folder_follows_the_umask(tmp_path):
    from heaparchive._staging import staging_dir

    old = os.umask(0o027)
    try:
        d = staging_dir(tmp_path / "out")
    finally:
        os.umask(old)
    assert stat.S_IMODE(d.stat().st_mode) == 0o750


def test_steps_one_line_each_off_a_terminal():
    from heaparchive._progress import StepPrinter

    buf = StringIO()
    p = StepPrinter("figures", buf, tty=False)
    p("fig2-series (1/2)")
    p("fig3-collapse (2/2)")
    p.close()
    lines = buf.getvalue().splitlines()
    assert len(lines) == 2 and lines[0].startswith("figures: fig2-series (1/2)")
    tty = StringIO()
    q = StepPrinter("report", tty, tty=True)
    q("a")
    q("b")
    q.close()
    assert tty.getvalue().count("\n") == 1 and "\rreport: b" in tty.getvalue()


def test_kernel_cache_check(tmp_path, monkeypatch):
    from heaparchive.pipeline import kernel_cache

    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path / "empty"))
    assert kernel_cache.modules_to_compile() == list(kernel_cache.KERNEL_MODULES)
    # an index newer than the source counts, wherever numba put it under the cache folder
    pkg = (tmp_path / "empty" / "measure_0123")
    pkg.mkdir(parents=True)
    (pkg / "_scan.box3-126.py311.nbi").write_bytes(b"")
    assert "measure/_scan.py" not in kernel_cache.modules_to_compile()


def test_subpixel_corner_in_metadata():
    from heaparchive.measure.geometry import CellGeometry

    meta = {"camera": {"px_per_cm": 20.0, "floor_row_px": 442.85, "wall_col_px": 45.66},
            "cell": {"closed_wall": "left"}}
    g = CellGeometry.from_metadata(meta)
    assert (g.floor_row_px, g.wall_col_px) == (443, 46)
    assert g.floor_offset_px == pytest.approx(-0.15) and g.wall_offset_px == pytest.approx(-0.34)
    right = CellGeometry.from_metadata({**meta, "cell": {"closed_wall": "right"}})
    assert right.wall_offset_px == pytest.approx(0.34)
    whole = CellGeometry.from_metadata({**meta, "camera": {"px_per_cm": 20.0, "floor_row_px": 440, "wall_col_px": 46}})
    assert (whole.floor_offset_px, whole.wall_offset_px) == (0.0, 0.0)


@pytest.mark.slow
def test_lens_recipe_calibrate_write_amend_reprocess(tmp_path):
    """The guide's recipe: calibrate --write (a lens model estimated), amend, reprocess: the corner written is
    sub-pixel and is the one process finds (no `calibration` flag); calibrate and process say the same rule."""
    arch = str(tmp_path / "arch")
    res = runner.invoke(app, ["synth", str(tmp_path / "s"), "--stem", "wide", "--k1", "-0.1", "--json"])
    assert res.exit_code == 0, res.output
    rid = json.loads(res.stdout)["run_id"]
    video, meta = tmp_path / "s" / "wide.mp4", tmp_path / "s" / "wide.json"
    assert runner.invoke(app, ["ingest", str(video), "--meta", str(meta), "--archive", arch]).exit_code == 0
    meta.chmod(0o644)
    res = runner.invoke(app, ["calibrate", str(video), "--meta", str(meta), "--write", "--json"])
    assert res.exit_code == 0, res.output
    cam = json.loads(meta.read_text())["camera"]
    assert "model" in cam and stat.S_IMODE(meta.stat().st_mode) == 0o644
    assert any(v != int(v) for v in (cam["floor_row_px"], cam["wall_col_px"]))  # sub-pixel kept
    assert runner.invoke(app, ["amend", rid, "--meta", str(meta), "--archive", arch]).exit_code == 0
    assert runner.invoke(app, ["reprocess", "--archive", arch]).exit_code == 0
    shown = json.loads(runner.invoke(app, ["show", rid, "--json", "--archive", arch]).stdout)
    assert shown["quality"]["status"] == "ok", shown["quality"]
    assert shown["calibration"]["disagreement_px"] < 0.5
    again = json.loads(runner.invoke(app, ["calibrate", str(video), "--meta", str(meta), "--json"]).stdout)
    assert again["used"] == shown["calibration"]["used"]


def test_the_guide_says_which_commands_take_archive_json_debug():
    """docs/user-guide.md, Set-up: the commands without --archive and without --json are the ones it names."""
    import typer.main

    group = typer.main.get_command(app)
    opts = {name: {o for p in cmd.params for o in getattr(p, "opts", [])} for name, cmd in group.commands.items()}
    no_archive = sorted(n for n, o in opts.items() if "--archive" not in o)
    no_json = sorted(n for n, o in opts.items() if "--json" not in o)
    no_debug = sorted(n for n, o in opts.items() if "--debug" not in o)
    assert no_archive == ["bench", "calibrate", "study", "synth"]
    assert no_json == ["plot", "study"] and no_debug == ["study"]
    guide = (__import__("pathlib").Path(__file__).resolve().parents[2] / "docs" / "user-guide.md").read_text()
    assert "`synth`, `calibrate`, `bench` and `study` work on\nfiles and take none" in guide
    assert "every one but `plot`" in guide
