"""Frame pacing for sources that play back at a fixed rate."""

import time


class Pacer:
    """Waits until the next frame slot of a ``fps`` clock (``None``: as fast as the reader reads).

    A reader that falls behind gets the next frame at once, without skipping any: a simulated or
    recorded source loses no frames by itself, so every gap the loop sees was injected.
    """

    def __init__(self, fps: float | None):
        self.period = 1.0 / fps if fps else 0.0
        self._next: float | None = None

    def wait(self) -> float:
        """Sleep until the next slot; returns ``perf_counter()`` at delivery (the frame's capture time)."""
        now = time.perf_counter()
        if self.period:
            if self._next is None or now > self._next + self.period:
                self._next = now  # start, or behind by more than a frame: restart the clock here
            elif now < self._next:
                time.sleep(self._next - now)
            self._next += self.period
        return time.perf_counter()
