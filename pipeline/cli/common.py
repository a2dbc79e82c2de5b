"""What every command module shares: the one-line error guard, exit codes, signals, options.

Every failure reaches the user as one line on stderr. Exit status: 0 done, 1 bad input (the
line names the file, the line where known, and the problem; also an internal error, whose
line says where the full traceback was written), 2 usage (click's own), 3 not localized
(``--require-localized``), 130 interrupted (SIGINT or SIGTERM: the run's temporary files are
removed on the way out and no output is left half-written).
"""

from __future__ import annotations

import contextlib
import os
import re
import signal
import sys
import tempfile
import traceback
from collections.abc import Callable, Iterator
from types import FrameType
from typing import Annotated, NoReturn, TypeVar

import click
import typer

__all__ = [
    "EXIT_BAD_INPUT",
    "EXIT_INTERRUPTED",
    "EXIT_NOT_LOCALIZED",
    "EXIT_USAGE",
    "BaseFrameOption",
    "Interrupted",
    "OdomFrameOption",
    "OdomTopicOption",
    "ProgressOption",
    "ScanTopicOption",
    "fail",
    "guard",
    "interrupts_raised",
]

T = TypeVar("T")

EXIT_BAD_INPUT = 1
EXIT_USAGE = 2
EXIT_NOT_LOCALIZED = 3
EXIT_INTERRUPTED = 130

ProgressOption = Annotated[
    bool, typer.Option("--progress/--no-progress", help="Progress bars on stderr.")
]


class Interrupted(KeyboardInterrupt):
    """Raised in the main thread when the process receives SIGTERM (as SIGINT raises)."""


def fail(message: str, code: int = EXIT_BAD_INPUT) -> NoReturn:
    """Print one error line to stderr and exit with ``code`` (1: bad input)."""
    typer.echo(f"error: {' '.join(message.split())}", err=True)
    raise typer.Exit(code=code)


def _raise_interrupted(signum: int, frame: FrameType | None) -> None:
    raise Interrupted(f"signal {signum}")


@contextlib.contextmanager
def interrupts_raised() -> Iterator[None]:
    """Within the block, SIGTERM raises ``Interrupted`` like SIGINT raises KeyboardInterrupt.

    So both unwind the stack: every ``with`` block removes its temporary files and folders.
    """
    import threading

    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGTERM, _raise_interrupted)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def _target_of(path: str) -> str:
    """Return the output a temporary beside it stands for (``dir/.NAME.XXXX.tmp.EXT``)."""
    while m := re.fullmatch(r"(.*/)?\.(.+)\.[A-Za-z0-9_]+\.tmp(\.[^./]*)?", path):
        path = f"{m.group(1) or ''}{m.group(2)}"  # a temporary of a temporary: unwrap both
    return path


def _os_error_line(exc: OSError) -> str:
    """Return ``file: problem`` for an operating-system error."""
    where = _target_of(str(exc.filename)) if exc.filename is not None else "?"
    if isinstance(exc, FileNotFoundError):
        return f"{where}: no such file"
    if isinstance(exc, IsADirectoryError):
        return f"{where}: is a directory, not a file"
    if isinstance(exc, NotADirectoryError):
        return f"{where}: a parent of this path is a file, not a folder"
    if isinstance(exc, PermissionError):
        return f"{where}: permission denied"
    return f"{where}: {exc.strerror or exc}"


def _write_traceback(exc: BaseException) -> str:
    """Write the full traceback of ``exc`` to a file in the temporary folder; return its path."""
    text = "".join(traceback.format_exception(type(exc), exc, exc.__traceback__))
    try:
        fd, path = tempfile.mkstemp(prefix="mcl-traceback-", suffix=".txt")
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            f.write(f"mcl {' '.join(sys.argv[1:])}\n\n{text}")
    except OSError:  # pragma: no cover - no writable temporary folder
        return "(not written: no writable temporary folder)"
    return path


def _interrupted_inside(exc: BaseException) -> bool:
    """Return whether ``exc`` was caused by an interrupt (Numba wraps one in a SystemError)."""
    seen: set[int] = set()
    cur: BaseException | None = exc
    while cur is not None and id(cur) not in seen:
        if isinstance(cur, KeyboardInterrupt):
            return True
        seen.add(id(cur))
        cur = cur.__cause__ or cur.__context__
    return False


def guard(fn: Callable[[], T]) -> T:
    """Run ``fn``; turn every failure into one line on stderr and a documented exit status."""
    from converters.errors import InputError

    try:
        with interrupts_raised():
            return fn()
    except (click.exceptions.Exit, click.exceptions.Abort, click.ClickException, SystemExit):
        raise
    except InputError as exc:
        fail(str(exc))
    except KeyboardInterrupt:
        fail("interrupted", EXIT_INTERRUPTED)
    except OSError as exc:
        fail(_os_error_line(exc))
    except MemoryError:
        fail(
            "out of memory; lower --particles (n_particles) or the map size, or set "
            "MCL_MEMORY_LIMIT_GB to what this machine can spare"
        )
    except Exception as exc:
        if _interrupted_inside(exc):  # a signal raised inside a compiled kernel's callback
            fail("interrupted", EXIT_INTERRUPTED)
        message = " ".join(str(exc).split())[:200]
        where = _write_traceback(exc)
        fail(f"internal error: {type(exc).__name__}: {message} (full traceback in {where})")


ScanTopicOption = Annotated[
    str | None,
    typer.Option(
        "--scan-topic", help="LaserScan topic of a bag (default: its one LaserScan topic)."
    ),
]
OdomTopicOption = Annotated[
    str | None,
    typer.Option(
        "--odom-topic",
        help="nav_msgs/Odometry topic of a bag (default: its one Odometry topic, else /tf).",
    ),
]
OdomFrameOption = Annotated[
    str | None,
    typer.Option(
        "--odom-frame",
        help="Odometry frame for odometry from /tf (default: the Odometry messages' or odom).",
    ),
]
BaseFrameOption = Annotated[
    str | None,
    typer.Option(
        "--base-frame",
        help="Robot frame for odometry from /tf (default: base_footprint, else base_link).",
    ),
]
