"""Progress lines (hertzode.io.progress): on a terminal only, the figures they promise."""

from __future__ import annotations

import io
import re

from hertzode.io.progress import Progress, SweepProgress


class Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_nothing_is_drawn_off_a_terminal_or_when_disabled():
    pipe = io.StringIO()
    p = Progress(pipe)
    p(1e-4, 3, 2e-4)
    p.close()
    assert pipe.getvalue() == ""
    term = Terminal()
    q = Progress(term, enabled=False)
    q(1e-4, 3, 2e-4)
    q.close()
    assert term.getvalue() == ""


def test_a_run_shows_time_events_share_and_time_left():
    term = Terminal()
    p = Progress(term)
    p.start -= 10.0  # 10 s elapsed
    p(5e-5, 42, 2e-4)
    text = term.getvalue()
    assert text.startswith("\r") and len(text) == 1 + Progress.WIDTH
    assert "t = 5.000000e-05 s, 42 events, 10.0 s elapsed,  25.0 %" in text
    # a quarter done in 10 s: about 30 s left
    assert re.search(r"about 30 s left", text), text
    p(1e-4, 50, None)  # no end known: no share, no time left
    assert "%" not in term.getvalue().split("\r")[-1]
    p.close()
    assert term.getvalue().endswith("\n")


def test_a_sweep_shows_points_done_failed_and_left():
    term = Terminal()
    bar = SweepProgress(4, 2, term)
    bar.start -= 6.0
    bar.update(failed=False)
    bar.update(failed=True)
    last = term.getvalue().split("\r")[-1]
    assert last.startswith("hertzode sweep: 2/4 done (1 failed), 2 left, 6.0 s")
    assert "about 6 s left; 2 done before" in last  # 3 s a point, 2 points left
    bar.close()
    assert term.getvalue().endswith("\n")
    empty = Terminal()
    SweepProgress(0, 5, empty).close()  # nothing to run: no line
    assert empty.getvalue() == ""
