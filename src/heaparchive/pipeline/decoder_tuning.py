"""Pick the decoder's thread count for one worker by timing the run's first tasks.

With one worker the decoder runs in a helper thread beside the measuring
(`decode_ahead.DecodeAhead`). Whether FFmpeg's own frame threads help then
depends on the codec and the frame size, not on anything known in advance:
they make some passes slower and others faster (docs/benchmarks.md, "Notes
moved from the code"). So the first tasks of a long pass try both, in the
order A B B A (a steady change of the content along the video then weighs on
both alike), and the rest of the pass uses the faster. Decoding is bit-exact
whatever the thread count, so the choice changes the time only, never a
result.
"""

from __future__ import annotations

import threading

__all__ = ["DecoderTuner", "TRIAL_ORDER", "TRIAL_FRAMES", "MIN_FRAMES"]

TRIAL_ORDER = (0, 1, 1, 0)  # which option each trial task uses
TRIAL_FRAMES = 128  # frames per trial task
MIN_FRAMES = 2 * len(TRIAL_ORDER) * TRIAL_FRAMES  # shorter passes are not worth the trials


class DecoderTuner:
    """Shared by the tasks of one pass: `threads(trial)` is the thread count a
    task decodes with (its trial's option, or after the trials the faster
    one); `record` takes each trial's time per frame."""

    def __init__(self, options: tuple[int, int] = (0, 1)):
        self.options = tuple(options)
        self._spent = [0.0, 0.0]  # seconds per option
        self._frames = [0, 0]
        self._trials_left = len(TRIAL_ORDER)
        self._lock = threading.Lock()

    def threads(self, trial: int | None) -> int:
        if trial is not None:
            return self.options[TRIAL_ORDER[trial]]
        return self.options[self.best]

    def record(self, trial: int, frames: int, seconds: float) -> None:
        k = TRIAL_ORDER[trial]
        with self._lock:
            self._spent[k] += float(seconds)
            self._frames[k] += int(frames)
            self._trials_left -= 1

    @property
    def best(self) -> int:
        """The option with less time per frame once every trial is in (else the first)."""
        with self._lock:
            if self._trials_left > 0 or min(self._frames) == 0:
                return 0
            rate = [s / f for s, f in zip(self._spent, self._frames)]
        return 0 if rate[0] <= rate[1] else 1

    def report(self) -> dict:
        """Per option: thread count and measured ms per frame (for the timings)."""
        with self._lock:
            return {f"decoder_threads_{o}_ms_per_frame": (1e3 * s / f if f else None)
                    for o, s, f in zip(self.options, self._spent, self._frames)}

    def __reduce__(self):  # a copy in another process starts afresh
        return (DecoderTuner, (self.options,))
