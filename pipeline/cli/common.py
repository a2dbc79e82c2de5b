"""What every command module shares: the one-line error guard and common options."""

from __future__ import annotations

from collections.abc import Callable
from typing import Annotated, TypeVar

import typer

__all__ = ["ProgressOption", "fail", "guard"]

T = TypeVar("T")

ProgressOption = Annotated[
    bool, typer.Option("--progress/--no-progress", help="Progress bars on stderr.")
]


def fail(message: str) -> None:
    """Print one error line to stderr and exit 1."""
    typer.echo(f"error: {message}", err=True)
    raise typer.Exit(code=1)


def guard(fn: Callable[[], T]) -> T:
    """Run ``fn``; turn known input errors into one line on stderr and exit status 1."""
    from converters.errors import InputError

    try:
        return fn()
    except InputError as exc:
        fail(str(exc))
    except FileNotFoundError as exc:
        fail(f"{exc.filename}: no such file")
    except KeyboardInterrupt:
        fail("interrupted")
    raise AssertionError("unreachable")
