"""One worker on all-intra video: two decoder threads on alternate blocks give the same products as one."""

from __future__ import annotations


import cv2
import numpy as np
import pytest

from heaparchive.archive.repo import Archive  # noqa: E402
from heaparchive.operations.ingest import ingest  # noqa: E402
from heaparchive.inputs.video import probe, read_frames  # noqa: E402
from heaparchive.pipeline.spec import load_spec  # noqa: E402
from heap_scenes import compute_with_decoders, make_scene  # noqa: E402


@pytest.fixture(scope="module", params=["mjpeg", "png-folder"])
def mjpeg_run(tmp_path_factory, request):
    """An MJPEG run, or the same frames as a folder of PNG files (both all-intra)."""
    d = tmp_path_factory.mktemp("intra")
    s = make_scene(d / "scene", 61, codec="mjpeg", mode="fixed", F_cm2_s=3.0, h_cm=3.0)
    video = s.video
    if request.param == "png-folder":
        video = d / "frames"
        video.mkdir()
        for i, img in read_frames(s.video, probe(s.video)):
            cv2.imwrite(str(video / f"frame_{i:05d}.png"), img)
    rid = ingest(d / "arch", video, s.meta, s.rig_log).run_id
    return Archive.open(d / "arch"), rid


@pytest.mark.parametrize("pipeline", ["standard", "quick"])
def test_two_intra_decoders_give_the_same_products(mjpeg_run, monkeypatch, pipeline):
    arch, rid = mjpeg_run
    spec = load_spec(pipeline)
    out = {}
    for n in (1, 2):
        out[n], seen = compute_with_decoders(arch, rid, spec, monkeypatch, n)
        assert seen == {n}  # the full-rate tasks used that many decoders
    (m1, s1, sum1, t1), (m2, s2, sum2, t2) = out[1], out[2]
    assert sum1 == sum2
    assert t1["frames_decoded"] == t2["frames_decoded"]
    for k in m1:
        np.testing.assert_array_equal(np.asarray(m1[k]), np.asarray(m2[k]), err_msg=k)
    for k in s1:
        if not k.startswith("_"):
            np.testing.assert_array_equal(s1[k], s2[k], err_msg=k)
