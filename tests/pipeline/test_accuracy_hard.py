"""Accuracy of the whole pipeline on the hard scenes of a real rig: a rolled camera, a lens with its model in
the metadata, a hand passing in front of the cell, 12 px/cm in 480x360 frames, the container 1 cm above the
apex, both polarities. Each scene is held to the targets (`heaparchive.study.accuracy.TARGETS`, t_c within
max(0.5 s, 2 %)) and must find the truth's regime.

The scenes are small (480x360) and short: F_in and h are chosen so that the transition comes within ~10 s,
and the video ends a few seconds after it. F_in 0.75 at 12 px/cm with h 1 cm (X_c 2.45 cm = 29 px, a first
plateau of 4 frames) is at the limit of what the frames resolve: it is in the trust study
(`heaparchive study trust`, docs/stress.md), where a miss must come out suspect.
"""

from __future__ import annotations

import pytest

from heaparchive.study.accuracy import abs_errors, outside_targets
from test_accuracy import run_scene

SMALL = dict(width_px=480, height_px=360, mode="fixed")

# (id, synth parameters)
HARD = [
    ("roll+3-mjpeg", dict(SMALL, F_cm2_s=3.0, h_cm=0.5, codec="mjpeg", roll_deg=3.0, duration_s=9.0, seed=61)),
    ("roll-3-dark-mpeg4", dict(SMALL, F_cm2_s=3.0, h_cm=0.5, codec="mpeg4", polarity="dark", roll_deg=-3.0,
                               duration_s=9.0, seed=62)),
    ("lens-k1-0.1-model", dict(SMALL, F_cm2_s=3.0, h_cm=0.5, codec="mjpeg", k1=-0.1, camera_model_in_meta=True,
                               duration_s=9.0, seed=63)),
    ("hand-passing-dark", dict(SMALL, F_cm2_s=3.0, h_cm=0.5, codec="mjpeg", polarity="dark", occluder="hand",
                               duration_s=9.0, seed=64)),
    ("12ppc-h1-F2.43-mpeg4", dict(SMALL, F_cm2_s=2.43, h_cm=1.0, codec="mpeg4", px_per_cm=12.0, duration_s=12.0,
                                  seed=65)),
    ("12ppc-h1-F2.68-dark-mpeg4", dict(SMALL, F_cm2_s=2.68, h_cm=1.0, codec="mpeg4", polarity="dark",
                                       px_per_cm=12.0, duration_s=12.5, seed=66)),
]
SLOW = [
    ("12ppc-h1-F1.5-dark-mjpeg", dict(SMALL, F_cm2_s=1.5, h_cm=1.0, codec="mjpeg", polarity="dark",
                                      px_per_cm=12.0, duration_s=8.5, seed=76)),
    ("h1-F1.5-mjpeg", dict(SMALL, F_cm2_s=1.5, h_cm=1.0, codec="mjpeg", duration_s=9.0, seed=67)),
]


def check_hard(found: dict, truth: dict) -> None:
    bad = outside_targets(found, truth)
    assert not bad, f"outside the targets: {bad}; all errors: {abs_errors(found, truth)}"


CASES = HARD + [pytest.param(n, p, marks=pytest.mark.slow, id=n) for n, p in SLOW]


@pytest.mark.parametrize("name,params", CASES, ids=[n for n, _ in HARD] + [n for n, _ in SLOW])
def test_hard_scene_within_targets(tmp_path_factory, name, params):
    check_hard(*run_scene(tmp_path_factory, name, params))
