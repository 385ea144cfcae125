import pytest

from heap_scenes import SceneCache


@pytest.fixture(scope="session")
def scenes(tmp_path_factory):
    return SceneCache(tmp_path_factory.mktemp("scenes"))
