"""`synth` never overwrites an existing stem silently, and --force replaces only its own files (issue 28)."""

from __future__ import annotations

from typer.testing import CliRunner

from heaparchive._cli.app import app
from helpers import one_error_line

runner = CliRunner()
TINY = ["--duration", "2", "--width", "160", "--height", "120", "--fps", "10"]


def _synth(out, *args):
    return runner.invoke(app, ["synth", str(out), *TINY, *map(str, args)])


def test_an_existing_stem_is_refused_then_replaced_with_force(tmp_path):
    out = tmp_path / "scenes"
    assert _synth(out, "--seed", "1").exit_code == 0
    before = (out / "run.mp4").read_bytes()
    one_error_line(_synth(out, "--seed", "2"), "already holds the synthetic run 'run'")
    assert (out / "run.mp4").read_bytes() == before
    res = _synth(out, "--seed", "2", "--force")
    assert res.exit_code == 0, res.output
    assert (out / "run.mp4").read_bytes() != before
    assert _synth(out, "--stem", "other").exit_code == 0  # another stem beside it: fine


def test_force_never_replaces_files_synth_did_not_write(tmp_path):
    out = tmp_path / "scenes"
    out.mkdir()
    (out / "run.json").write_text('{"mine": true}')
    one_error_line(_synth(out, "--force"), "run.json for stem 'run', not written by synth")
    assert (out / "run.json").read_text() == '{"mine": true}'
    assert _synth(out, "--stem", "b").exit_code == 0
    (out / "b.rig.csv").write_text("edited")
    one_error_line(_synth(out, "--stem", "b", "--force"), "b.rig.csv for stem 'b', not as synth wrote it")
    assert (out / "b.rig.csv").read_text() == "edited"
    arch = tmp_path / "arch"
    (arch / "icechunk" / "refs").mkdir(parents=True)
    (arch / "heaparchive.lock").write_text("")
    one_error_line(_synth(arch, "--force"), "holds a heaparchive archive")
    assert sorted(p.name for p in arch.iterdir()) == ["heaparchive.lock", "icechunk"]
