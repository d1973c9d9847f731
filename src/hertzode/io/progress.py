"""Progress lines on stderr for long work (only on a terminal, never with --quiet).

One line, redrawn in place (:class:`ProgressLine`); :class:`Progress` reports a run
(simulated time reached, events, time left), :class:`SweepProgress` a sweep (points done,
failed, left, time left).
"""

from __future__ import annotations

import sys
import time
from typing import TextIO

__all__ = ["Progress", "ProgressLine", "SweepProgress"]


class ProgressLine:
    """One stderr line redrawn in place, and ended by :meth:`close`.

    Parameters
    ----------
    stream : file, optional
        Where to draw (default ``sys.stderr``).
    enabled : bool, optional
        Draw at all; default: only if ``stream`` is a terminal.
    """

    #: the width a line is padded and cut to
    WIDTH = 100

    def __init__(self, stream: TextIO | None = None, enabled: bool | None = None) -> None:
        self.stream = stream if stream is not None else sys.stderr
        if enabled is None:
            enabled = bool(getattr(self.stream, "isatty", lambda: False)())
        self.enabled = enabled
        self.start = time.perf_counter()
        self._drawn = False

    @property
    def elapsed(self) -> float:
        """Seconds since the line was made."""
        return time.perf_counter() - self.start

    def draw(self, line: str) -> None:
        """Replace the line by ``line`` (if enabled)."""
        if not self.enabled:
            return
        self.stream.write("\r" + line.ljust(self.WIDTH)[: self.WIDTH])
        self.stream.flush()
        self._drawn = True

    def close(self) -> None:
        """End the line, if one was drawn."""
        if self.enabled and self._drawn:
            self.stream.write("\n")
            self.stream.flush()


def _time_left(elapsed: float, frac: float) -> str:
    return f", about {elapsed * (1 - frac) / frac:.0f} s left" if 0 < frac < 1 else ""


class Progress(ProgressLine):
    """Callable ``progress(t, n_events, end_time)`` that redraws one stderr line.

    Shows the simulated time reached, the events so far, and, when the end time is
    known, the share done and an estimate of the time left.
    """

    def __call__(self, t: float, n_events: int, end_time: float | None) -> None:
        if not self.enabled:
            return
        elapsed = self.elapsed
        line = f"hertzode: t = {t:.6e} s, {n_events} events, {elapsed:.1f} s elapsed"
        if end_time:
            frac = min(t / end_time, 1.0)
            line += f", {100 * frac:5.1f} %" + _time_left(elapsed, frac)
        self.draw(line)


class SweepProgress(ProgressLine):
    """A sweep's line: points done (failed), left, and the time left; drawn at once.

    Parameters
    ----------
    total : int
        Points to run.
    skipped : int
        Points found done by an earlier run of the sweep (resumed), not counted in
        ``total``.
    """

    WIDTH = 120

    def __init__(
        self, total: int, skipped: int, stream: TextIO | None = None, enabled: bool | None = None
    ) -> None:
        super().__init__(stream, enabled)
        self.enabled = self.enabled and total > 0
        self.total, self.skipped = total, skipped
        self.done = self.failed = 0
        self.update_line()

    def update(self, failed: bool) -> None:
        """One more point done (``failed`` or not)."""
        self.done += 1
        self.failed += int(failed)
        self.update_line()

    def update_line(self) -> None:
        left = self.total - self.done
        elapsed = self.elapsed
        line = (
            f"hertzode sweep: {self.done}/{self.total} done ({self.failed} failed), "
            f"{left} left, {elapsed:.1f} s"
        )
        if self.done and left:
            line += _time_left(elapsed, self.done / self.total)
        if self.skipped:
            line += f"; {self.skipped} done before"
        self.draw(line)

    def close(self) -> None:
        """End the line (a sweep's line is drawn from the start, so always)."""
        if self.enabled:
            self._drawn = True
        super().close()
