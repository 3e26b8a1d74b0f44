"""Ctrl-C during a run: taken between chunks, so that a chunk is stored whole or not at all.

Both executors (``inprocess`` and ``cluster``) run their chunk loop under
:func:`deferred_interrupt`: the first Ctrl-C is recorded and raised as KeyboardInterrupt at
the next check, a second one at once.
"""

from __future__ import annotations

import contextlib
import signal
import threading
from collections.abc import Callable, Iterator
from typing import Any


def in_main_thread() -> bool:
    """Whether this is the main thread (the only one that may set signal handlers)."""
    return threading.current_thread() is threading.main_thread()


@contextlib.contextmanager
def deferred_interrupt() -> Iterator[Callable[[], bool]]:
    """Ctrl-C recorded instead of raised inside the block; yields a function telling whether
    it came. A second Ctrl-C interrupts at once. (Outside the main thread: never.)"""
    if not in_main_thread():
        yield lambda: False
        return
    seen: list[bool] = []

    def record(signum: int, frame: Any) -> None:
        if seen:
            raise KeyboardInterrupt
        seen.append(True)

    previous = signal.signal(signal.SIGINT, record)
    try:
        yield lambda: bool(seen)
    finally:
        signal.signal(signal.SIGINT, previous)
