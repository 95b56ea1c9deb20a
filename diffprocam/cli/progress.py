"""Telling the user what a long first step is doing, without a word when it is quick."""

import sys
import threading


class SlowStepNotice:
    """Print ``message`` on stderr if the step is still running ``after_s`` seconds after this is made;
    :meth:`done` ends the step (and the notice, if it has not been printed). The default 3 s is above a
    warm run's compile-cache loads (about a second on a busy 2-core machine).

    For steps that are slow only the first time, such as compiling the warp (XLA and numba, a minute
    on a fresh install, then loaded from the on-disk caches in well under a second): later runs stay
    silent, and a first run says why it is waiting."""

    def __init__(self, message: str, after_s: float = 3.0):
        self._timer = threading.Timer(after_s, print, (message,), {"file": sys.stderr, "flush": True})
        self._timer.daemon = True
        self._timer.start()

    def done(self) -> None:
        self._timer.cancel()
