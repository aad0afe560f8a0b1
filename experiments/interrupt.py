"""SIGTERM handled as Ctrl-C: an orderly stop instead of an abrupt end.

Inside :func:`terminate_as_interrupt` a SIGTERM raises :class:`Terminated` (a
KeyboardInterrupt) in the main thread, so everything that cleans up after Ctrl-C also runs for
``kill PID``: a sweep stops its workers, consolidates its tables and writes its metadata, an
atomic write removes its temporary file. The first SIGTERM restores the previous handler, so a
second one ends the process at once. The ``heatsim`` command exits with 128 + the signal
number (143 for SIGTERM, 130 for Ctrl-C).
"""

from __future__ import annotations

import signal
import threading
from collections.abc import Iterator
from contextlib import contextmanager

__all__ = ["Terminated", "terminate_as_interrupt"]


class Terminated(KeyboardInterrupt):
    """The process received ``signum`` (SIGTERM); ``exit_status`` = 128 + signum."""

    def __init__(self, signum: int = signal.SIGTERM):
        super().__init__(f"terminated by signal {signum}")
        self.signum = int(signum)
        self.exit_status = 128 + self.signum


@contextmanager
def terminate_as_interrupt(signals=(signal.SIGTERM,)) -> Iterator[None]:
    """Raise :class:`Terminated` on ``signals`` inside the block (main thread only; in other
    threads the block runs unchanged, as signals cannot be handled there)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    old = {}

    def handler(signum, frame):
        for s, h in old.items():  # a second signal ends the process at once
            signal.signal(s, h)
        raise Terminated(signum)

    for s in signals:
        old[s] = signal.signal(s, handler)
    try:
        yield
    finally:
        for s, h in old.items():
            signal.signal(s, h)
