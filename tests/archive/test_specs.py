"""Pipeline specs: shipped files, a stable sha256 over the normalised content, one-line refusals."""

from __future__ import annotations

import pytest
from typer.testing import CliRunner

from heaparchive._cli.app import app
from heaparchive.errors import SpecError
from heaparchive.pipeline import provenance as prov
from heaparchive.pipeline.spec import available, load_spec, parse_spec

runner = CliRunner()

PLAIN = """name = "mine"
[decode]
stride = 2
[transition]
plateau_min_s = 0.2
"""

# the same spec: comments, other key and table order, defaults spelled out
DRESSED = """# my pipeline
name = "mine"           # the name is part of the spec

[transition]            # only the plateau differs from the defaults
min_fit_s = 1.0         # the default, spelled out
plateau_min_s = 0.2

[products]
wall_line = true
surface = true

[decode]
background_s = 0.5
chunk_frames = 256
stride = 2

[measure]
"""


def _write(tmp_path, name: str, text: str):
    p = tmp_path / name
    p.write_text(text)
    return p


def test_shipped_pipelines_load():
    assert {"standard", "quick"} <= set(available())
    std, quick = load_spec("standard"), load_spec("quick")
    assert std.name == "standard" and quick.name == "quick"
    assert std.sha256 != quick.sha256
    assert len(std.sha256) == 64 and std.sha256 == load_spec("standard").sha256


def test_hash_ignores_comments_order_and_spelled_out_defaults(tmp_path):
    a = load_spec(_write(tmp_path, "a.toml", PLAIN))
    b = load_spec(_write(tmp_path, "b.toml", DRESSED))
    assert a.to_dict() == b.to_dict()
    assert a.sha256 == b.sha256
    assert a.step_sha256() == b.step_sha256()


def test_shipped_standard_equals_its_minimal_form(tmp_path):
    """standard.toml spells out its decode/products defaults in comments-laden TOML."""
    minimal = load_spec(_write(tmp_path, "s.toml", 'name = "standard"\n'))
    assert minimal.sha256 == load_spec("standard").sha256


@pytest.mark.parametrize("section,old,new", [
    ("transition", "plateau_min_s = 0.2", "plateau_min_s = 0.3"),
    ("decode", "stride = 2", "stride = 3"),
    ("decode", "stride = 2", "stride = 2\nbackground_s = 0.75"),
    ("products", "[transition]", "[products]\nsurface = false\n[transition]"),
    ("measure", "[transition]", "[measure]\nthreshold = 0.6\n[transition]"),
])
def test_hash_changes_with_a_real_parameter(tmp_path, section, old, new):
    base = load_spec(_write(tmp_path, "a.toml", PLAIN))
    changed = load_spec(_write(tmp_path, "b.toml", PLAIN.replace(old, new)))
    assert changed.sha256 != base.sha256
    a, b = base.step_sha256(), changed.step_sha256()
    assert {k for k in a if a[k] != b[k]} == {section}


def test_step_keys_treat_int_and_float_alike():
    a = parse_spec({"name": "x", "transition": {"min_fit_s": 1.0}, "decode": {"background_s": 1.0}})
    b = parse_spec({"name": "x", "transition": {"min_fit_s": 1}, "decode": {"background_s": 1}})
    ma, mb = prov.measure_key(a, "sha", {}), prov.measure_key(b, "sha", {})
    assert ma == mb
    assert prov.analysis_key(a, ma, {}, None) == prov.analysis_key(b, mb, {}, None)


def test_pipeline_sha256_treats_int_and_float_alike():
    a = parse_spec({"name": "x", "transition": {"min_fit_s": 1.0}})
    b = parse_spec({"name": "x", "transition": {"min_fit_s": 1}})
    assert a.sha256 == b.sha256


def test_chunking_is_not_part_of_the_measure_key():
    a = parse_spec({"name": "x", "decode": {"chunk_frames": 64}})
    b = parse_spec({"name": "x", "decode": {"chunk_frames": 512}})
    c = parse_spec({"name": "x", "decode": {"stride": 2}})
    assert prov.measure_key(a, "sha", {}) == prov.measure_key(b, "sha", {}) != prov.measure_key(c, "sha", {})


BAD = [
    ("not toml", "name = \n", "not valid TOML"),
    ("unknown section", 'name = "x"\n[decoder]\nstride = 1\n', "decoder"),
    ("unknown decode key", 'name = "x"\n[decode]\nstrides = 2\n', "strides"),
    ("wrong type", 'name = "x"\n[decode]\nstride = "two"\n', "decode.stride"),
    ("out of range", 'name = "x"\n[decode]\nstride = 0\n', "decode.stride"),
    ("missing name", '[decode]\nstride = 1\n', "name"),
    ("bad name", 'name = "../x"\n', "name"),
    ("unknown transition key", 'name = "x"\n[transition]\nthreshold_xx = 1\n', "threshold_xx"),
    ("bad transition value", 'name = "x"\n[transition]\nplateau_min_s = -1\n', "transition.plateau_min_s"),
    ("unknown measure key", 'name = "x"\n[measure]\nnope = 1\n', "nope"),
    ("not utf-8", None, "not valid TOML"),
]


@pytest.mark.parametrize("case,text,match", BAD, ids=[b[0] for b in BAD])
def test_bad_spec_file_is_one_line_exit_1(tmp_path, tiny_run, case, text, match):
    p = tmp_path / "bad.toml"
    if text is None:
        p.write_bytes(b'name = "\xff\xfe"\n')
    else:
        p.write_text(text)
    with pytest.raises(SpecError, match=match.replace(".", r"\.")):
        load_spec(p)
    video, meta, rig = tiny_run
    arch = tmp_path / "arch"
    assert runner.invoke(app, ["ingest", str(video), "--meta", str(meta), "--archive", str(arch)]).exit_code == 0
    for cmd in (["process", "--all"], ["reprocess"], ["reprocess", "--dry-run"]):
        res = runner.invoke(app, [*cmd, "--pipeline", str(p), "--archive", str(arch)])
        assert res.exit_code == 1, (cmd, res.output)
        lines = [ln for ln in res.stderr.splitlines() if ln.strip()]
        assert len(lines) == 1 and lines[0].startswith("error: pipeline") and match in lines[0], lines
        assert "Traceback" not in res.output


@pytest.mark.parametrize("value,match", [("nosuch", "no pipeline named 'nosuch'"),
                                         ("missing.toml", "file not found")])
def test_unknown_pipeline_name_or_file(tmp_path, value, match):
    res = runner.invoke(app, ["process", "--all", "--pipeline", value, "--archive", str(tmp_path / "a")])
    assert res.exit_code == 1
    assert match in res.stderr and len(res.stderr.strip().splitlines()) == 1
