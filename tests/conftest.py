import pytest

from helpers import RIG, write_meta, write_video


@pytest.fixture
def tiny_run(tmp_path):
    """A 20-frame MJPEG video with valid metadata and rig log."""
    video = write_video(tmp_path / "tiny.avi")
    meta = write_meta(tmp_path / "tiny.json")
    rig = tmp_path / "tiny.rig.csv"
    rig.write_text(RIG)
    return video, meta, rig
