"""The progress bar: silent for short runs and when disabled, then done/total, rate, ETA."""

from __future__ import annotations

import io

from hubrod_sweep.progress import Progress, format_seconds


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
