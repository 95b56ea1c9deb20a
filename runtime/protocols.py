"""What the live loop asks of a depth source and of a projector sink, as structural types.

Sources and sinks are duck-typed: any object with these members plugs into :class:`~runtime.LiveLoop`,
shipped (``runtime.sources``, ``runtime.sinks``, ``runtime.ros``) or written by a user, and nothing
subclasses these Protocols. They state the contract once, for type checkers and for ``isinstance``
(which, for a ``runtime_checkable`` Protocol, checks that the members exist, not their signatures).
"""

from typing import Protocol, runtime_checkable

import numpy as np

from .frames import Frame


@runtime_checkable
class Source(Protocol):
    """Depth frames in, one per :meth:`read`.

    **Attributes:** ``camera_size``: ``(w, h)`` of the depth images, known once the source is open (the
    size a :class:`~diffprocam.render.Warper` is built for).
    """

    camera_size: tuple[int, int]

    def read(self) -> Frame | None:
        """The next frame, or ``None`` when none arrived in time.

        **Raises:** :class:`~runtime.SourceDisconnected` while the device is gone (a later read reopens
        it); :class:`~runtime.SourceExhausted` at the end of a finite recording.
        """

    def close(self) -> None:
        """Release the device or file (whoever opened the source closes it; the loop does not)."""


@runtime_checkable
class Sink(Protocol):
    """Projector frames out, one per :meth:`write`."""

    def write(self, image: np.ndarray) -> None:
        """Show or store one projector frame, uint8 ``(H, W, 3)`` RGB. An exception is counted as a sink
        error and the loop goes on with the next frame."""

    def close(self) -> None:
        """Release the display or file (whoever opened the sink closes it; the loop does not)."""


@runtime_checkable
class ThreadBoundSink(Sink, Protocol):
    """A sink bound to the thread that uses it (an SDL window): the loop's output thread calls
    :meth:`open` before its first :meth:`write`."""

    def open(self) -> None:
        """Acquire the display in the calling thread."""
