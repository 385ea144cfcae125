import pytest

from typer.testing import CliRunner

from helpers import RIG, write_meta, write_video


@pytest.fixture
def tiny_run(tmp_path):
    """A 20-frame MJPEG video with valid metadata and rig log."""
    video = write_video(tmp_path / "tiny.avi")
    meta = write_meta(tmp_path / "tiny.json")
    rig = tmp_path / "tiny.rig.csv"
    rig.write_text(RIG)
    return video, meta, rig


@pytest.fixture
def tiny_archive(tmp_path, tiny_run):
    """An archive (tmp_path/arch) holding `tiny_run`, ingested with its rig log through the CLI."""
    from heaparchive._cli.app import app

    video, meta, rig = tiny_run
    path = tmp_path / "arch"
    res = CliRunner().invoke(app, ["ingest", str(video), "--meta", str(meta), "--rig-log", str(rig),
                                   "--archive", str(path)])
    assert res.exit_code == 0, res.output
    return path
