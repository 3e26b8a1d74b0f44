"""The progress bar: silent for short runs and when disabled, then done/total, rate, ETA."""

from __future__ import annotations

import io

from hubrod_sweep.execute.progress import Progress, format_seconds


def test_disabled_or_short_runs_draw_nothing():
    stream = io.StringIO()
    bar = Progress(100, enabled=False, stream=stream, show_after=0.0)
    bar.advance(50)
    bar.close()
    quick = Progress(100, enabled=True, stream=stream, show_after=60.0)
    quick.advance(100)
    quick.close()
    assert stream.getvalue() == "" and bar.done == 50


def test_bar_shows_cases_rate_and_eta():
    stream = io.StringIO()
    bar = Progress(200, enabled=True, done=20, stream=stream, show_after=0.0)
    bar.advance(80)
    text = stream.getvalue()
    assert text.startswith("\r[") and "100/200 cases" in text and "cases/s" in text
    assert "ETA" in text and "?" not in text
    bar.close()
    assert stream.getvalue().endswith("\n")


def test_format_seconds():
    assert format_seconds(4.24) == "4.2 s"
    assert format_seconds(185) == "3m05s"
    assert format_seconds(7620) == "2h07m"


def test_heartbeat_shows_a_run_whose_first_chunk_takes_long(monkeypatch):
    """Before any chunk ends (numba compiling in worker processes, heavy cases), the bar
    still appears and its time moves on; after close nothing more is drawn."""
    import time

    from hubrod_sweep.execute import progress

    monkeypatch.setattr(progress, "HEARTBEAT", 0.02)
    stream = io.StringIO()
    bar = Progress(10, enabled=True, stream=stream, show_after=0.0)
    deadline = time.perf_counter() + 5.0
    while stream.getvalue().count("\r") < 2 and time.perf_counter() < deadline:
        time.sleep(0.01)
    text = stream.getvalue()
    assert text.count("\r") >= 2 and "0/10 cases" in text and "ETA ?" in text and " in, " in text
    bar.close()
    closed = stream.getvalue()
    assert closed.endswith("\n")
    time.sleep(0.1)
    assert stream.getvalue() == closed


def test_a_shorter_line_blanks_the_end_of_the_longer_one_before():
    stream = io.StringIO()
    bar = Progress(1000, enabled=True, stream=stream, show_after=0.0)
    bar._draw(force=True)
    first = stream.getvalue()[1:]
    bar.line = lambda: "short"  # (a line shorter than the one drawn)
    bar._draw(force=True)
    bar.close()
    second = stream.getvalue()[1 + len(first) :].rstrip("\n")
    assert second == "\r" + "short" + " " * (len(first) - len("short"))
