"""A one-line progress bar on stderr: cases done of total, rate, time taken and left.

It is redrawn as chunks finish and, between them, by a heartbeat thread, so that a run
whose first chunks take long (numba compiling kernels in worker processes, heavy cases)
shows that it is alive rather than nothing.
"""

from __future__ import annotations

import sys
import threading
import time
from typing import TextIO

SHOW_AFTER = 2.0  # [s] the bar appears only then, so short runs stay silent
REDRAW_EVERY = 0.2  # [s] least time between two redraws
BAR_WIDTH = 28  # characters of the bar itself
HEARTBEAT = 1.0  # [s] redraw at least this often while no chunk finishes (the time moves on)


def format_seconds(seconds: float) -> str:
    """``"4.2 s"``, ``"3m05s"`` or ``"2h07m"``."""
    if seconds < 60:
        return f"{seconds:.1f} s"
    minutes, secs = divmod(int(round(seconds)), 60)
    if minutes < 60:
        return f"{minutes}m{secs:02d}s"
    hours, minutes = divmod(minutes, 60)
    return f"{hours}h{minutes:02d}m"


class Progress:
    """Counts finished cases and redraws a bar on ``stream`` (stderr by default) when
    ``enabled`` (callers pass False for ``--quiet`` or a non-terminal stderr), from
    ``show_after`` seconds on; ``done``: cases already finished (a resumed run).
    """

    def __init__(
        self,
        total: int,
        enabled: bool = True,
        done: int = 0,
        stream: TextIO | None = None,
        show_after: float = SHOW_AFTER,
    ) -> None:
        self.total, self.done, self.enabled = total, done, enabled
        self.stream = stream if stream is not None else sys.stderr
        self.show_after = show_after
        self.start = time.perf_counter()
        self._first = done
        self._drawn = False
        self._width = 0  # (of the line last drawn)
        self._last = -float("inf")
        self._lock = threading.Lock()  # (the heartbeat thread draws too)
        self._stop = threading.Event()
        self._heart: threading.Thread | None = None
        if enabled:
            self._heart = threading.Thread(target=self._beat, name="progress", daemon=True)
            self._heart.start()

    @property
    def elapsed(self) -> float:
        """Seconds since the run started."""
        return time.perf_counter() - self.start

    def line(self) -> str:
        """The bar's text: bar, cases done/total, rate, time taken and time left."""
        elapsed = self.elapsed
        rate = (self.done - self._first) / elapsed if elapsed > 0 else 0.0
        left = (self.total - self.done) / rate if rate > 0 else float("inf")
        filled = int(BAR_WIDTH * self.done / max(1, self.total))
        bar = "#" * filled + "-" * (BAR_WIDTH - filled)
        eta = format_seconds(left) if left != float("inf") else "?"
        return (
            f"[{bar}] {self.done}/{self.total} cases  {rate:.1f} cases/s  "
            f"{format_seconds(elapsed)} in, ETA {eta}"
        )

    def advance(self, cases: int) -> None:
        """Record ``cases`` more finished cases and redraw if due."""
        with self._lock:
            self.done += cases
            if self.enabled:
                self._draw(force=self.done >= self.total)

    def _draw(self, force: bool = False) -> None:
        """Redraw (under the lock) once the run is SHOW_AFTER old, at most every
        REDRAW_EVERY unless ``force``."""
        now = self.elapsed
        if now < self.show_after or (now - self._last < REDRAW_EVERY and not force):
            return
        self._last = now
        text = self.line()
        # (blanks over the end of a longer line before it: "ETA 10.0 s" -> "ETA 9.9 s")
        self.stream.write("\r" + text + " " * max(0, self._width - len(text)))
        self.stream.flush()
        self._width = len(text)
        self._drawn = True

    def _beat(self) -> None:
        """The heartbeat: redraw every HEARTBEAT s until ``close``."""
        while not self._stop.wait(HEARTBEAT):
            with self._lock:
                if self.elapsed - self._last >= HEARTBEAT:
                    self._draw()

    def close(self) -> None:
        """Stop the heartbeat and end the bar's line (if it was drawn)."""
        self._stop.set()
        if self._heart is not None:
            self._heart.join()
            self._heart = None
        with self._lock:
            if self._drawn:
                self.stream.write("\n")
                self.stream.flush()
                self._drawn = False
