"""Progress lines on stderr for long runs (only on a terminal, never with --quiet)."""

from __future__ import annotations

import sys
import time
from typing import TextIO

__all__ = ["Progress"]


class Progress:
    """Callable ``progress(t, n_events, end_time)`` that redraws one stderr line.

    Shows the simulated time reached, the events so far, and, when the end time is
    known, the share done and an estimate of the time left.
    """

    def __init__(self, stream: TextIO | None = None, enabled: bool | None = None) -> None:
        self.stream = stream if stream is not None else sys.stderr
        if enabled is None:
            enabled = bool(getattr(self.stream, "isatty", lambda: False)())
        self.enabled = enabled
        self.start = time.perf_counter()
        self._drawn = False

    def __call__(self, t: float, n_events: int, end_time: float | None) -> None:
        if not self.enabled:
            return
        elapsed = time.perf_counter() - self.start
        line = f"hertzode: t = {t:.6e} s, {n_events} events, {elapsed:.1f} s elapsed"
        if end_time:
            frac = min(t / end_time, 1.0)
            line += f", {100 * frac:5.1f} %"
            if 0 < frac < 1:
                line += f", about {elapsed * (1 - frac) / frac:.0f} s left"
        self.stream.write("\r" + line.ljust(100)[:100])
        self.stream.flush()
        self._drawn = True

    def close(self) -> None:
        """End the progress line."""
        if self.enabled and self._drawn:
            self.stream.write("\n")
            self.stream.flush()
