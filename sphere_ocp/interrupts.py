"""Holding Ctrl-C back over a stretch of work that must not be cut (a result swapped into
place, a CVODES step that would turn the signal into a failed integration)."""

from __future__ import annotations

import contextlib
import signal
import threading
from collections.abc import Iterator

__all__ = ["sigint_held"]


@contextlib.contextmanager
def sigint_held() -> Iterator[list[int]]:
    """Hold SIGINT while the block runs (main thread, under Python's own handler only;
    elsewhere the block runs as is). The list it yields gets each signal that came, for
    the caller to act on, during the block or after it."""
    held: list[int] = []
    if threading.current_thread() is not threading.main_thread():
        yield held
        return
    previous = signal.getsignal(signal.SIGINT)
    if previous is not signal.default_int_handler:  # ignored, or someone else's: as is
        yield held
        return
    signal.signal(signal.SIGINT, lambda signum, frame: held.append(signum))
    try:
        yield held
    finally:
        signal.signal(signal.SIGINT, previous)
