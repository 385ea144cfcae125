"""Small synthetic scenes built once per session (320x240, 15 fps, a few s)."""

from __future__ import annotations

import pytest

from _synth_helpers import SMALL
from heaparchive.synth import SceneParams, generate, simulate


@pytest.fixture(scope="session")
def small_params() -> SceneParams:
    return SceneParams(**SMALL)


@pytest.fixture(scope="session")
def small_scene(tmp_path_factory, small_params):
    """A lossless (FFV1) small fixed-h scene on disk: SynthResult."""
    out = tmp_path_factory.mktemp("small")
    return generate(out, small_params, codec="ffv1")


@pytest.fixture(scope="session")
def long_fixed_truth():
    """Truth of a default-physics fixed-h run up to the open end (no pixels)."""
    return simulate(fps=15.0, duration_s=200.0, seed=1)


@pytest.fixture(scope="session")
def long_variable_truth():
    """Truth of a variable-h run (h0 = 23.5 cm) up to the open end (no pixels)."""
    return simulate(mode="variable", fps=15.0, duration_s=200.0, seed=2)
