"""The guard: every failure is one stderr line and a documented exit status."""

from __future__ import annotations

import os
import re
import signal
from pathlib import Path

import pytest
import typer
from typer.testing import CliRunner

from converters.errors import InputError
from pipeline.cli.common import EXIT_BAD_INPUT, EXIT_INTERRUPTED, guard


def _invoke(fn: object) -> tuple[int, str]:
    app = typer.Typer()

    @app.command()
    def main() -> None:
        guard(fn)  # type: ignore[arg-type]

    result = CliRunner().invoke(app, [])
    return result.exit_code, result.output


def _raise(exc: BaseException) -> object:
    def fn() -> None:
        raise exc

    return fn


@pytest.mark.parametrize(
    ("exc", "line"),
    [
        (InputError("a.log", "bad token", 3), "error: a.log:3: bad token"),
        (FileNotFoundError(2, "No such file", "gone.log"), "error: gone.log: no such file"),
        (IsADirectoryError(21, "Is a directory", "out"), "error: out: is a directory, not a file"),
        (PermissionError(13, "Permission denied", "ro.tum"), "error: ro.tum: permission denied"),
        (MemoryError(), "error: out of memory; lower --particles"),
        (
            OSError(28, "No space left on device", "/o/.r.rrd.x1y2.tmp.rrd"),
            "error: /o/r.rrd: No space",
        ),
        (  # a writer's own temporary inside a staged one
            OSError(28, "No space left on device", "/o/..s.json.a1.tmp.json.b2.tmp.json"),
            "error: /o/s.json: No space",
        ),
    ],
)
def test_known_failures_are_one_line_exit_1(exc: BaseException, line: str) -> None:
    code, out = _invoke(_raise(exc))
    assert code == EXIT_BAD_INPUT
    assert out.strip().startswith(line) and len(out.strip().splitlines()) == 1


def test_interrupt_exits_130() -> None:
    code, out = _invoke(_raise(KeyboardInterrupt()))
    assert code == EXIT_INTERRUPTED and out.strip() == "error: interrupted"


def test_sigterm_unwinds_like_sigint(tmp_path: Path) -> None:
    marker = tmp_path / "cleaned"

    def fn() -> None:
        try:
            os.kill(os.getpid(), signal.SIGTERM)
            signal.sigtimedwait([], 0)  # let the handler run
        finally:
            marker.write_text("yes")

    code, _ = _invoke(fn)
    assert code == EXIT_INTERRUPTED and marker.read_text() == "yes"
    assert signal.getsignal(signal.SIGTERM) == signal.SIG_DFL


def test_internal_error_names_the_traceback_file(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    monkeypatch.setattr("tempfile.tempdir", str(tmp_path))
    code, out = _invoke(_raise(ZeroDivisionError("division by zero")))
    assert code == EXIT_BAD_INPUT and len(out.strip().splitlines()) == 1
    m = re.search(
        r"internal error: ZeroDivisionError: division by zero \(full traceback in (\S+)\)", out
    )
    assert m is not None
    assert "Traceback (most recent call last)" in Path(m.group(1)).read_text()


def test_interrupt_wrapped_by_a_compiled_kernel_exits_130() -> None:
    def fn() -> None:
        try:
            raise KeyboardInterrupt
        except KeyboardInterrupt as exc:
            raise SystemError("CPUDispatcher returned a result with an exception set") from exc

    code, out = _invoke(fn)
    assert code == EXIT_INTERRUPTED and out.strip() == "error: interrupted"
