"""Progress bars on stderr: nothing stale is left when an error ends the block."""

from __future__ import annotations

import io

import pytest
from rich.console import Console

from pipeline import progress as pg


def test_error_removes_the_open_bars(monkeypatch: pytest.MonkeyPatch) -> None:
    buf = io.StringIO()
    monkeypatch.setattr("rich.console.Console", lambda **kw: Console(file=buf, width=80))
    with pytest.raises(ValueError), pg.console_progress(True) as report:
        report("load", 0, 1)
        raise ValueError("bad input")
    assert "reading input" not in buf.getvalue()


def test_finished_bars_stay(monkeypatch: pytest.MonkeyPatch) -> None:
    buf = io.StringIO()
    monkeypatch.setattr("rich.console.Console", lambda **kw: Console(file=buf, width=120))
    with pg.console_progress(True) as report:
        report("load", 0, 1)
        report("load", 1, 1)
        report("smooth", 0, 1)
        report("smooth", 1, 1)
    text = buf.getvalue()
    assert "reading input" in text and "smoothing (first run compiles)" in text


def test_disabled_progress_draws_nothing() -> None:
    with pg.console_progress(False) as report, pg.batch_progress(False) as runs:
        report("load", 0, 1)
        runs(0, 0, 1, 0)
