"""Small, short runs so the whole rigsim test set stays fast."""
import cv2
import numpy as np
import pytest

from heaparchive.rigsim import make_run

TINY = dict(px_per_cm=12.0, width=480, height=360, fps=25, F_in=2.0, mode="fixed", h_cm=2.0, X_c=3.0,
            theta_s=33.5, duration_s=3.0, uneven_light=0.0, flicker=0.0, ticks="none", dust=False)


def read_frames(path):
    cap = cv2.VideoCapture(path)
    out = []
    while True:
        ok, f = cap.read()
        if not ok:
            break
        out.append(cv2.cvtColor(f, cv2.COLOR_BGR2GRAY).astype(np.float32))
    cap.release()
    return out


@pytest.fixture
def tiny_run(tmp_path):
    def make(name="run", seed=0, **kw):
        p = dict(TINY)
        p.update(kw)
        return make_run(str(tmp_path / name), seed=seed, **p)
    return make
