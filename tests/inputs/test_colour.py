"""Colour footage: which grey picture a run is read as (`heaparchive.inputs.colour`).

Greyscale footage, and colour-encoded footage with flat chroma, is read as luma (no projection);
hue-only contrast gets the Fisher projection; the projection is the same whether a frame is read
whole or cropped (the background model is built on whole frames, the passes read the ROI)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from heaparchive.inputs import colour
from heaparchive.inputs.video import probe, read_frames
from heaparchive.synth import generate

SMALL = dict(width_px=320, height_px=240, fps=15.0, h_cm=0.5, duration_s=9.0, seed=3)


def _projection(res):
    meta = json.loads(res.meta.read_text())
    info = probe(res.video, fps=meta["camera"]["fps"] if res.video.is_dir() else None)
    return colour.run_projection(res.video, info, meta, 8, int(0.9 * (info.n_frames - 1))), info


@pytest.fixture(scope="module")
def hue_h264(tmp_path_factory):
    return generate(tmp_path_factory.mktemp("hue"), codec="h264", colour="hue", **SMALL)


@pytest.mark.parametrize("codec", ["mpeg4", "h264", "ffv1"])
def test_grey_footage_is_read_as_luma(tmp_path, codec):
    """Grey scenes (yuv420p with flat chroma, or a gray stream) get no projection."""
    proj, _ = _projection(generate(tmp_path, codec=codec, **SMALL))
    assert proj is None
    assert colour.projection_entry(proj) == {"name": "luma"}


def test_hue_only_contrast_gets_a_projection_far_better_than_luma(hue_h264):
    proj, _ = _projection(hue_h264)
    assert proj is not None
    assert proj.fisher >= colour.FISHER_GAIN * proj.fisher_luma
    d = colour.projection_entry(proj)
    assert d["name"] == "fisher" and d["space"] == "YCbCr" and len(d["weights"]) == 3


@pytest.mark.parametrize("box", [(37, 201, 19, 311), (1, 239, 3, 317), (100, 101, 5, 6)])
def test_the_projection_is_the_same_whole_or_cropped(hue_h264, box):
    proj, info = _projection(hue_h264)
    whole = [f for _, f in read_frames(hue_h264.video, info, 60, 63, colour=proj)]
    part = [f for _, f in read_frames(hue_h264.video, info, 60, 63, colour=proj, crop=box)]
    r0, r1, c0, c1 = box
    assert len(whole) == 3 and all(np.array_equal(a[r0:r1, c0:c1], b) for a, b in zip(whole, part))


def test_a_colour_frame_folder_is_read_in_colour(tmp_path):
    res = generate(tmp_path, codec="png", colour="hue", **dict(SMALL, duration_s=6.0))
    proj, info = _projection(res)
    assert proj is not None
    frames = [f for _, f in read_frames(res.video, info, 0, 2, colour=proj)]
    assert frames[0].dtype == np.uint8 and frames[0].shape == (240, 320)


def _classes(rng, d_luma: float, d_chroma: float, n: int = 4000):
    """(empty frames, sand frame) components: a lower half that changed by (d_luma, d_chroma, -d_chroma)."""
    base = np.array([100.0, 128.0, 128.0], np.float32)[:, None, None]
    empty = base + rng.normal(0, 2.0, (4, 3, 40, 100)).astype(np.float32)
    sand = base + rng.normal(0, 2.0, (3, 40, 100)).astype(np.float32)
    sand[:, 20:] += np.array([d_luma, d_chroma, -d_chroma], np.float32)[:, None, None]
    return empty, sand


def test_fisher_choice_on_known_classes():
    rng = np.random.default_rng(0)
    # chroma contrast, hardly any luma: the projection, weighted on the chroma
    p = colour.fisher_projection(*_classes(rng, 1.0, 25.0))
    assert p is not None and abs(p.weights[1]) > 5 * abs(p.weights[0])
    # luma contrast only: no projection separates clearly better than luma
    assert colour.fisher_projection(*_classes(rng, 40.0, 0.0)) is None
    # no contrast at all: nothing changed, luma (and the run then fails as a grey one does)
    assert colour.fisher_projection(*_classes(rng, 0.0, 0.0)) is None


def test_the_projected_means_land_inside_the_grey_range():
    rng = np.random.default_rng(1)
    empty, sand = _classes(rng, 1.0, 25.0)
    p = colour.fisher_projection(empty, sand)
    grey = lambda c: p._grey(c[0], c[1] * np.float32(p.weights[1]) + c[2] * np.float32(p.weights[2]))  # noqa: E731
    g_sand, g_bg = grey(sand)[25:35].mean(), grey(empty[0])[25:35].mean()
    assert abs(g_bg - colour.LEVEL_BG) < 3 and abs(g_sand - colour.LEVEL_SAND) < 3


@pytest.mark.parametrize("d_luma", [0.0, 1.0, 40.0])
def test_flat_chroma_is_what_the_fisher_choice_gives(d_luma):
    """Constant Cb and Cr (a grey camera's yuv420p): `flat_chroma` says so, and the full choice is luma too."""
    rng = np.random.default_rng(2)
    empty, sand = _classes(rng, d_luma, 0.0)
    empty[:, 1:], sand[1:] = 128.0, 128.0
    empty[:, 2], sand[2] = 131.0, 131.0
    assert colour.flat_chroma(empty, sand)
    assert colour.fisher_projection(empty, sand) is None
    sand[1, 5, 5] = 129.0  # one chroma sample off: not flat (the full choice decides)
    assert not colour.flat_chroma(empty, sand)
