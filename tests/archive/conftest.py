import pytest

from heap_scenes import SceneCache


@pytest.fixture(scope="session")
def scenes(tmp_path_factory):
    """Small synthetic runs, made once per session (copy them with `scenes.folder`)."""
    return SceneCache(tmp_path_factory.mktemp("scenes"))
