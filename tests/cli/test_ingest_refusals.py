"""Every refused input: one line naming the problem, exit 1, archive exactly as it was."""

from __future__ import annotations

import json

import cv2
import numpy as np
import pytest
from typer.testing import CliRunner

from heaparchive._cli.app import app
from heaparchive.archive.repo import Archive
from heaparchive.archive import layout
from helpers import one_error_line, write_frames, write_meta, write_video

runner = CliRunner()


@pytest.fixture
def archive_with_run(tiny_archive):
    return tiny_archive


def _state(arch):
    a = Archive.open(arch)
    return a.head(), layout.run_ids(a.read().root), len(a.history())


def _refused(arch, args, match):
    before = _state(arch)
    res = runner.invoke(app, ["ingest", *map(str, args), "--archive", str(arch)])
    line = one_error_line(res, match)
    assert _state(arch) == before
    return line


def test_ingest_then_same_video_again_writes_nothing(archive_with_run, tiny_run):
    video, meta, rig = tiny_run
    before = _state(archive_with_run)
    res = runner.invoke(app, ["ingest", str(video), "--meta", str(meta), "--json", "--archive", str(archive_with_run)])
    assert res.exit_code == 0
    out = json.loads(res.stdout)
    assert out["status"] == "exists" and out["run_id"] == "tiny-run"
    assert _state(archive_with_run) == before


def test_raw_inputs_bit_exact(archive_with_run, tiny_run):
    video, meta, rig = tiny_run
    root = Archive.open(archive_with_run).read().root
    g = layout.run_group(root, "tiny-run")
    assert b"".join(layout.read_bytes(g["raw/video"])) == video.read_bytes()
    assert b"".join(layout.read_bytes(g["raw/rig_log"])) == rig.read_bytes()
    assert g.attrs["video"]["n_frames"] == 20
    assert list(layout.read_rig(g).container_cm) == [1.65, 1.65, 1.95]


def test_empty_video(archive_with_run, tmp_path, tiny_run):
    (tmp_path / "e.avi").write_bytes(b"")
    _refused(archive_with_run, [tmp_path / "e.avi", "--meta", tiny_run[1]], "empty")


def test_not_a_video(archive_with_run, tmp_path, tiny_run):
    (tmp_path / "n.mp4").write_text("this is not a video at all" * 10)
    _refused(archive_with_run, [tmp_path / "n.mp4", "--meta", tiny_run[1]], "not a readable video")


@pytest.mark.parametrize("fourcc,ext", [("MJPG", ".avi"), ("mp4v", ".mp4"), ("FFV1", ".mkv")])
def test_truncated_video(archive_with_run, tmp_path, tiny_run, fourcc, ext):
    full = write_video(tmp_path / f"full{ext}", n=60, fourcc=fourcc, seed=3)
    data = full.read_bytes()
    (tmp_path / f"t{ext}").write_bytes(data[: len(data) * 2 // 3])
    line = _refused(archive_with_run, [tmp_path / f"t{ext}", "--meta", tiny_run[1]], "t" + ext)
    assert "truncated" in line or "not a readable video" in line or "damaged" in line


def test_missing_video(archive_with_run, tmp_path, tiny_run):
    _refused(archive_with_run, [tmp_path / "nope.avi", "--meta", tiny_run[1]], "not found")


def test_frame_folder_mixed_sizes(archive_with_run, tmp_path):
    folder = write_frames(tmp_path / "frames", odd=3)
    meta = write_meta(tmp_path / "f.json", run_id="frames-run", camera__fps=30, camera__floor_row_px=40)
    _refused(archive_with_run, [folder, "--meta", meta], "mixed sizes")


@pytest.mark.parametrize("odd,match", [(np.full((48, 64), 4000, np.uint16), "mixes 8- and 16-bit frames"),
                                       (np.full((48, 64), 0.5, np.float32), "float32 pixels")])
def test_frame_folder_bad_depth(archive_with_run, tmp_path, odd, match):
    folder = write_frames(tmp_path / "frames")
    cv2.imwrite(str(folder / "frame_0002.tif"), odd)  # the third frame, as TIFF
    (folder / "frame_0002.png").unlink()
    meta = write_meta(tmp_path / "f.json", run_id="frames-run", camera__fps=30, camera__floor_row_px=40)
    _refused(archive_with_run, [folder, "--meta", meta], match)


def test_frame_folder_needs_fps(archive_with_run, tmp_path):
    folder = write_frames(tmp_path / "frames")
    meta = write_meta(tmp_path / "f.json", run_id="frames-run", camera__floor_row_px=40)
    _refused(archive_with_run, [folder, "--meta", meta], "camera.fps")


@pytest.mark.parametrize("change,match", [
    ({"cell__length_cm": ...}, "cell.length_cm"),
    ({"feed": ...}, "feed"),
    ({"feed__h_cm": ...}, "feed.h_cm"),
    ({"camera__px_per_cm": "34"}, "camera.px_per_cm"),
    ({"camera__floor_row_px": -0.5}, "camera.floor_row_px"),  # sub-pixel is kept (calibrate --write), negative is not
    ({"camera__px_per_cm": -3.0}, "camera.px_per_cm"),
    ({"feed__h_cm": 150.0}, "feed.h_cm"),
    ({"feed__mode": "sometimes"}, "feed.mode"),
    ({"cell__closed_wall": "top"}, "cell.closed_wall"),
    ({"run_id": "../escape"}, "run_id"),
    ({"run_id": "con"}, "run_id: 'con' is a reserved device name on Windows"),
    ({"run_id": "LPT1.csv"}, "reserved device name on Windows"),
    ({"run_id": "Nul"}, "no export could write its files"),
    ({"camera__floor_row_px": 5000}, "camera.floor_row_px"),
    ({"date": 20260314}, "date"),
    ({"date": "2026-13-45"}, "date"),
])
def test_bad_metadata(archive_with_run, tmp_path, tiny_run, change, match):
    meta = write_meta(tmp_path / "bad.json", **change)
    video = write_video(tmp_path / "other.avi", seed=7)
    _refused(archive_with_run, [video, "--meta", meta], match)


def test_metadata_not_json(archive_with_run, tmp_path):
    (tmp_path / "m.json").write_text("{not json")
    video = write_video(tmp_path / "other.avi", seed=7)
    _refused(archive_with_run, [video, "--meta", tmp_path / "m.json"], "not valid JSON")


def test_unknown_metadata_keys_are_kept(tmp_path, tiny_run):
    meta = write_meta(tmp_path / "m.json", lab_extra={"x": 1})
    arch = tmp_path / "a2"
    res = runner.invoke(app, ["ingest", str(tiny_run[0]), "--meta", str(meta), "--archive", str(arch)])
    assert res.exit_code == 0, res.output
    info = layout.run_info(Archive.open(arch).read().root, "tiny-run")
    assert info["metadata"]["lab_extra"] == {"x": 1}


@pytest.mark.parametrize("text,match", [
    ("t_s,container_cm\n0,1.0\n", "missing column"),
    ("t_s,event,container_cm\n0,position,abc\n", "container_cm"),
    ("t_s,event,container_cm\nzero,position,1.0\n", "t_s"),
    ("t_s,event,container_cm\n0,position,1.0\n1.0,position,1.1\n0.5,position,1.2\n", "decreases"),
    ("t_s,event,container_cm\n0,position,nan\n", "finite"),
    ("t_s,event,container_cm\n", "no data"),
    ('{"t_s": 0, "event": "position", "container_cm": 1.0}\n{"t_s": 1, "event": "position"}\n', "container_cm"),
    ('{"t_s": 0, "event": "position", "container_cm": NaN}\n', "finite"),
])
def test_bad_rig_log(archive_with_run, tmp_path, tiny_run, text, match):
    log = tmp_path / "bad.rig.csv"
    log.write_text(text)
    video = write_video(tmp_path / "other.avi", seed=8)
    meta = write_meta(tmp_path / "m.json", run_id="other")
    _refused(archive_with_run, [video, "--meta", meta, "--rig-log", log], match)


def test_rig_log_json_lines_accepted(tmp_path, tiny_run):
    log = tmp_path / "r.jsonl"
    log.write_text('{"t_s": 0, "event": "position", "container_cm": 1.5, "motor": 3}\n'
                   '# comment\n{"t_s": 0.5, "event": "laser_interrupt", "container_cm": 1.5}\n')
    arch = tmp_path / "a3"
    res = runner.invoke(app, ["ingest", str(tiny_run[0]), "--meta", str(tiny_run[1]), "--rig-log", str(log),
                              "--archive", str(arch)])
    assert res.exit_code == 0, res.output
    rig = layout.read_rig(layout.run_group(Archive.open(arch).read().root, "tiny-run"))
    assert rig.event == ("position", "laser_interrupt") and rig.extra["motor"] == ("3", "")


def test_unknown_archive_path(tmp_path, tiny_run):
    video, meta, rig = tiny_run
    res = runner.invoke(app, ["ingest", str(video), "--meta", str(meta), "--archive", str(tmp_path / "no" / "such" / "a")])
    assert res.exit_code == 1
    assert "does not exist" in res.stderr
    assert not (tmp_path / "no").exists()


def test_archive_path_is_foreign_folder(tmp_path, tiny_run):
    d = tmp_path / "notarchive"
    d.mkdir()
    (d / "precious.txt").write_text("keep me")
    res = runner.invoke(app, ["ingest", str(tiny_run[0]), "--meta", str(tiny_run[1]), "--archive", str(d)])
    assert res.exit_code == 1 and "not a heaparchive archive" in res.stderr
    assert sorted(p.name for p in d.iterdir()) == ["precious.txt"]


def test_read_commands_on_missing_archive(tmp_path):
    for args in (["runs"], ["show", "x"], ["log"]):
        res = runner.invoke(app, [*args, "--archive", str(tmp_path / "missing")])
        assert res.exit_code == 1 and "no archive" in res.stderr


def _rig(path, rows):
    path.write_text("t_s,event,container_cm\n" + "".join(f"{t},position,{c}\n" for t, c in rows))
    return path


def test_rig_log_must_cover_the_video(archive_with_run, tmp_path):
    """2 s of log for a 10 s video: refused, naming both spans."""
    video = write_video(tmp_path / "long.avi", n=300, seed=9)
    meta = write_meta(tmp_path / "m.json", run_id="long-run")
    log = _rig(tmp_path / "short.rig.csv", [(0.1 * i, 1.6) for i in range(21)])
    _refused(archive_with_run, [video, "--meta", meta, "--rig-log", log], "covers t = 0..2 s but the video runs")


def test_rig_log_below_the_feed_height_is_refused(archive_with_run, tmp_path):
    video = write_video(tmp_path / "v.avi", seed=9)
    meta = write_meta(tmp_path / "m.json", run_id="low-run", feed__h_cm=5.0)
    log = _rig(tmp_path / "low.rig.csv", [(0.0, 1.65), (0.5, 1.95)])
    _refused(archive_with_run, [video, "--meta", meta, "--rig-log", log], "below feed.h_cm = 5 cm")


def test_rig_log_of_another_feed_is_warned_loudly(tmp_path, tiny_run):
    video, _, _ = tiny_run
    meta = write_meta(tmp_path / "m.json", feed__h_cm=0.5)
    log = _rig(tmp_path / "high.rig.csv", [(0.0, 2.6), (0.5, 2.9)])
    res = runner.invoke(app, ["ingest", str(video), "--meta", str(meta), "--rig-log", str(log),
                              "--archive", str(tmp_path / "a")])
    assert res.exit_code == 0, res.output
    assert "warning: rig log: the container is never lower than 2.6 cm" in res.stderr
    info = layout.run_info(Archive.open(tmp_path / "a").read().root, "tiny-run")
    assert any("another run" in w for w in info["ingest"]["warnings"])


def test_same_video_again_still_checks_a_new_rig_log(archive_with_run, tiny_run, tmp_path):
    """The duplicate check does not skip the log: a bad one is refused, another good one is named."""
    video, meta, _ = tiny_run
    bad = _rig(tmp_path / "bad.rig.csv", [(0.0, 0.2), (0.5, 0.2)])
    _refused(archive_with_run, [video, "--meta", meta, "--rig-log", bad], "below feed.h_cm = 1.5 cm")
    other = _rig(tmp_path / "other.rig.csv", [(0.0, 1.6), (0.5, 1.7)])
    before = _state(archive_with_run)
    res = runner.invoke(app, ["ingest", str(video), "--meta", str(meta), "--rig-log", str(other), "--json",
                              "--archive", str(archive_with_run)])
    assert res.exit_code == 0 and json.loads(res.stdout)["status"] == "exists"
    assert any("heaparchive amend tiny-run --rig-log other.rig.csv" in w for w in json.loads(res.stdout)["warnings"])
    assert _state(archive_with_run) == before
