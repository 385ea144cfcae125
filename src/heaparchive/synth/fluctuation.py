"""Small slope fluctuations of the continuous regime (the paper's "noisy
oscillations of small amplitude" before the onset), pure numpy.

delta(t) is a smooth zero-mean signal (a sum of sinusoids with random periods
of 0.4-3 s and phases) scaled so that its standard deviation over the
continuous regime is exactly the set amount, faded in over the first and out
over the last FADE_S seconds. The kinematics turn it into a mass-neutral lobe
on the middle of the slope, so the measured mean slope moves by delta while
the toe X, and so the growth law, is untouched.
"""

from __future__ import annotations

import numpy as np

from heaparchive.synth.shape import lobe_tilt, smoothstep

__all__ = ["SlopeNoise", "NOISE_POS", "NOISE_SIG"]

#: the lobe that carries the fluctuation: centre and width as fractions of X
NOISE_POS, NOISE_SIG = 0.5, 0.2
N_MODES = 16
PERIOD_RANGE_S = (0.4, 3.0)
FADE_S = 0.5


class SlopeNoise:
    """delta(t) in degrees over [0, t_end] (zero outside)."""

    def __init__(self, std_deg: float, t_end: float, rng: np.random.Generator) -> None:
        lo, hi = np.log(PERIOD_RANGE_S[0]), np.log(PERIOD_RANGE_S[1])
        self._omega = 2.0 * np.pi / np.exp(rng.uniform(lo, hi, N_MODES))
        self._phase = rng.uniform(0.0, 2.0 * np.pi, N_MODES)
        self.t_end = float(t_end)
        grid = np.arange(0.0, self.t_end, 0.01)
        raw = self._raw(grid) if grid.size > 1 else np.zeros(1)
        sd = float(np.std(raw))
        self._gain = std_deg / sd if sd > 0 else 0.0
        self._mean = float(np.mean(raw))
        self.tilt = lobe_tilt(NOISE_POS, NOISE_SIG)

    def _raw(self, t: np.ndarray) -> np.ndarray:
        return np.sin(np.asarray(t)[..., None] * self._omega + self._phase).sum(axis=-1)

    def __call__(self, t: np.ndarray) -> np.ndarray:
        t = np.asarray(t, dtype=float)
        fade = smoothstep(t / FADE_S) * smoothstep((self.t_end - t) / FADE_S)
        return (self._raw(t) - self._mean) * self._gain * fade

    def lobe_amp(self, t: np.ndarray, X: np.ndarray, theta_deg: np.ndarray) -> np.ndarray:
        """Amplitude (cm) of the lobe that moves the measured slope of a heap
        of length X and slope theta by delta(t)."""
        th = np.radians(theta_deg)
        dtan = np.tan(th + np.radians(self(t))) - np.tan(th)
        return -dtan * X / self.tilt
