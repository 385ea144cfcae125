import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "archive"))

from heap_scenes import SceneCache  # noqa: E402


@pytest.fixture(scope="session")
def scenes(tmp_path_factory):
    return SceneCache(tmp_path_factory.mktemp("scenes"))
