"""Camera effects the generator does not model (`heaparchive.study.camera_effects`): the
effects themselves, and one back-lit scene with crushed darks end to end (before
measure step version 6 it gave X_c +29 %, t_c +15 s: the container's old place,
frozen into the reference, hid the heap above it)."""

from __future__ import annotations

import numpy as np
import pytest

from heaparchive.study import camera_effects as ce
from heaparchive.study.runner import TARGETS


def test_every_effect_keeps_the_frame_shape_and_is_seeded():
    img = np.random.default_rng(0).uniform(0, 255, (48, 64)).astype(np.float32)
    for name, f in ce.EFFECTS.items():
        outs = []
        for _ in range(2):
            rng, st = np.random.default_rng(5), {}
            outs.append([np.asarray(f(img + k, k, 30, 30.0, rng, st)) for k in range(3)])
        for a, b in zip(*outs):
            assert a.shape == img.shape and np.isfinite(a).all(), name
            np.testing.assert_array_equal(a, b, err_msg=name)  # the same seed, the same frames
    assert np.array_equal(ce.EFFECTS["none"](img, 0, 1, 30.0, None, {}), img)
    assert not np.allclose(ce.EFFECTS["blur"](img, 0, 1, 30.0, None, {}), img)


def test_unknown_effect_is_refused(tmp_path):
    with pytest.raises(ValueError, match="unknown camera effect"):
        ce.camera_effect_checks(tmp_path, effects=["fog"])
    assert not any(tmp_path.iterdir())  # before any scene is made


def test_back_lit_scene_with_crushed_darks(tmp_path):
    [row] = ce.camera_effect_checks(tmp_path, effects=["gamma-2"], bases=["back-lit"])
    assert row["error"] is None and row["regime_ok"]
    assert all(abs(row[k]) < tol for k, tol in TARGETS.items()), row
    assert not any(tmp_path.iterdir())  # the scene's folder is removed
