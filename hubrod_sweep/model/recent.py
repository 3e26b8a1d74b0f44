"""The last few values computed, by key: a small thread-safe least-recently-used cache.

Values keyed by a model's ``id`` should hold the model, so that the id is not reused while
the entry lives (``modes.RestFrequencyCache``, ``torque_exponential``'s modal bases).

The key is given apart from the computation: a digest of arrays, a model's identity, or the
inputs that would build it. ``functools.lru_cache`` keys a value by its function's own
arguments, which here are numpy arrays and models holding them (not hashable), so it does
not fit these call sites.
"""

from __future__ import annotations

import threading
from collections import OrderedDict
from collections.abc import Callable, Hashable
from typing import Any


class RecentValues:
    """The values of the last ``size`` keys asked for; safe to share between threads."""

    def __init__(self, size: int) -> None:
        self.size = size
        self._entries: OrderedDict[Hashable, Any] = OrderedDict()
        self._lock = threading.Lock()

    def get(self, key: Hashable, compute: Callable[[], Any]) -> Any:
        """The value of ``key``; ``compute()`` makes it on a miss (outside the lock)."""
        with self._lock:
            if key in self._entries:
                self._entries.move_to_end(key)
                return self._entries[key]
        value = compute()
        with self._lock:
            self._entries[key] = value
            self._entries.move_to_end(key)
            while len(self._entries) > self.size:
                self._entries.popitem(last=False)
        return value

    def clear(self) -> None:
        with self._lock:
            self._entries.clear()

    def __len__(self) -> int:
        return len(self._entries)
