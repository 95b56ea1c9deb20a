"""A single-slot mailbox: the latest-frame hand-over between two threads of the live loop.

A real-time consumer wants the newest frame, never a backlog: a queue in front of a stage that is slower
than its producer grows without bound and the latency with it. The mailbox holds at most one item; a
``put`` while the previous item is still unconsumed replaces it and counts it as dropped, so memory and
latency stay bounded however slow the consumer is, and the producer never waits.
"""

import threading


class MailboxClosed(Exception):
    """Raised by :meth:`Mailbox.take` once the mailbox is closed and empty."""


class Mailbox:
    """Latest-item slot shared by one producer and one consumer thread.

    **Attributes:** ``dropped``: items replaced before they were taken; ``delivered``: items taken.
    """

    def __init__(self):
        self._cond = threading.Condition()
        self._item = None
        self._full = False
        self._closed = False
        self.dropped = 0
        self.delivered = 0

    def put(self, item) -> bool:
        """Leave ``item`` for the consumer (never blocks); returns whether an unconsumed item was replaced."""
        with self._cond:
            replaced = self._full
            if replaced:
                self.dropped += 1
            self._item, self._full = item, True
            self._cond.notify()
            return replaced

    def take(self, timeout: float | None = None):
        """The newest item, waiting up to ``timeout`` seconds; ``None`` on timeout.

        **Raises:** :class:`MailboxClosed` when the mailbox is closed and holds nothing.
        """
        with self._cond:
            if not self._cond.wait_for(lambda: self._full or self._closed, timeout):
                return None
            if not self._full:
                raise MailboxClosed
            item, self._item, self._full = self._item, None, False
            self.delivered += 1
            return item

    def __len__(self) -> int:
        with self._cond:
            return int(self._full)

    def close(self) -> None:
        """Wake the consumer; it drains what is left, then gets :class:`MailboxClosed`."""
        with self._cond:
            self._closed = True
            self._cond.notify_all()
