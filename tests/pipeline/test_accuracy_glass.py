"""A dusty glass (issue 25 §3): static haze patches of up to 45 % opacity over a quarter of the cell and
fine dust veil sand and back plate alike; the area must not be biased. Targets: X_c and F_in within 1 %,
the other numbers within the accuracy targets, and no flag on a run that is within them."""

from __future__ import annotations

import pytest

from heaparchive.study.accuracy import abs_errors

from test_accuracy import check, run_scene

GLASS = [
    ("haze-bright-mpeg4", dict(mode="fixed", F_cm2_s=2.68, h_cm=1.5, codec="mpeg4", haze_opacity=0.45,
                               haze_cover=0.25, dust_specks=50, seed=3)),
    pytest.param("haze-dark-right-14ppc-variable", dict(mode="variable", F_cm2_s=2.0, h0_cm=14.0, codec="mjpeg",
                                                        polarity="dark", closed_wall="right", px_per_cm=14.0,
                                                        haze_opacity=0.45, haze_cover=0.25, dust_specks=50, seed=6),
                 marks=pytest.mark.slow),
]


def test_haze_hidden_behind_a_low_container_is_flagged_not_silent(tmp_path_factory):
    """The limit: a haze patch behind the container resting low in the first frames is not in the reference
    (the back plate there is interpolated); when the container lifts, the veiled plate reads as sand. The
    run must then be flagged (h against the feed, t0), never a silent wrong number."""
    found, truth = run_scene(tmp_path_factory, "haze-behind-container",
                             dict(mode="fixed", F_cm2_s=2.0, h_cm=2.0, codec="mjpeg", polarity="dark",
                                  closed_wall="right", px_per_cm=14.0, haze_opacity=0.45, haze_cover=0.25,
                                  dust_specks=50, seed=6))
    e = abs_errors(found, truth)
    if e["X_c_rel"] > 0.03 or e["F_in_rel"] > 0.02:
        assert found["quality"]["status"] == "suspect", (e, found["quality"])


@pytest.mark.parametrize("name,params", GLASS)
def test_a_dusty_glass_does_not_bias_the_area(tmp_path_factory, name, params):
    found, truth = run_scene(tmp_path_factory, name, params)
    check(found, truth)
    e = abs_errors(found, truth)
    assert e["X_c_rel"] < 0.01 and e["F_in_rel"] < 0.01, e
    assert found["quality"]["status"] == "ok", found["quality"]
