"""An object frozen into the reference, covered in the sand frame by sand of its own grey level.

Back-lit, both the sand and an opaque container are near-black silhouettes. A
container resting low before the run is then in the reference, and in the
sand frame the heap covering its old place shows no change there: it looks
like air, and at the tip of the revealed part (where the container's old place
sticks out above the heap) that "air" touches the real air above. The repair
must still take the whole old place (the heap's column goes on above it).
"""

from __future__ import annotations

import numpy as np
import pytest

from heaparchive.measure.background import BackgroundModel
from heaparchive.measure.geometry import CellGeometry

H, W, PPC = 240, 320, 16.0
PLATE, SAND, OBJECT = 200.0, 12.0, 8.0
OLD = (slice(150, 200), slice(0, 40))  # the container's place before the run (rows, columns)


def _plate(rng) -> np.ndarray:
    yy, xx = np.mgrid[0:H, 0:W].astype(np.float32)
    return PLATE - 0.05 * xx + 0.03 * yy  # uneven light


def _frame(base: np.ndarray, rng, noise: float = 2.0) -> np.ndarray:
    return np.clip(base + rng.normal(0.0, noise, base.shape), 0, 255).astype(np.uint8)


def _scene(sand_level: float, seed: int = 0):
    rng = np.random.default_rng(seed)
    plate = _plate(rng)
    early = plate.copy()
    early[OLD] = OBJECT
    late = plate.copy()
    x = np.arange(W, dtype=np.float32)
    height = np.clip(96.0 - np.tan(np.radians(30.0)) * x, 0, None)  # apex 6 cm at the wall
    rows = np.arange(H, dtype=np.float32)[:, None]
    heap = rows >= (H - height)[None, :]
    late[heap] = sand_level
    late[40:90, 0:40] = OBJECT  # the container has risen above the heap
    frames = np.stack([_frame(early, rng) for _ in range(9)])
    return frames, _frame(late, rng), plate, heap


@pytest.mark.parametrize("sand_level", [SAND, 60.0])
def test_the_old_place_of_a_container_is_repaired_under_sand_of_its_grey_level(sand_level):
    frames, late, plate, heap = _scene(sand_level)
    geometry = CellGeometry(PPC, H, 0, "left", W / PPC)
    bg = BackgroundModel.from_frames(frames, geometry, sand_frame=late)
    assert bg.polarity == -1
    inner = (slice(OLD[0].start + 3, OLD[0].stop - 3), slice(0, OLD[1].stop - 3))
    err = np.abs(bg.ref[inner] - plate[inner])
    # the whole old place, up to the wall, is the plate again (the sand level only
    # changes whether the sand frame shows a change there)
    assert np.median(err) < 8.0 and np.percentile(err, 95) < 25.0
    # and nothing far from it was touched
    far = np.zeros((H, W), bool)
    far[:, 120:] = True
    assert np.abs(bg.ref[far] - plate[far]).max() < 12.0
