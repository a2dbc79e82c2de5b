"""The thin typer CLI `mcl`: parse flags, import lazily, print known errors as one line."""

from __future__ import annotations

import sys
from collections.abc import Callable
from pathlib import Path
from typing import Annotated, TypeVar

import typer

app = typer.Typer(
    name="mcl",
    help="Monte Carlo localization for course logs and ROS 2 MCAP: convert, run, inspect.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)

T = TypeVar("T")


def _fail(message: str) -> None:
    """Print one error line to stderr and exit 1."""
    typer.echo(f"error: {message}", err=True)
    raise typer.Exit(code=1)


def _guard(fn: Callable[[], T]) -> T:
    """Run ``fn``; turn known input errors into one line on stderr and exit status 1."""
    from converters.errors import InputError

    try:
        return fn()
    except InputError as exc:
        _fail(str(exc))
    except FileNotFoundError as exc:
        _fail(f"{exc.filename}: no such file")
    except KeyboardInterrupt:
        _fail("interrupted")
    raise AssertionError("unreachable")


@app.command()
def convert(
    log: Annotated[str, typer.Argument(help="Course log file (.log or .log.gz) or bundled log name.")],
    map_path: Annotated[
        Path | None,
        typer.Option("--map", help="Map: bee-map .dat[.gz] or ROS map.yaml (default: bundled Wean)."),
    ] = None,
    output: Annotated[
        Path | None, typer.Option("-o", "--output", help="Output .mcap (default: runs/<log>.mcap).")
    ] = None,
    skip_bad_lines: Annotated[
        bool, typer.Option("--skip-bad-lines", help="Skip malformed lines and count them.")
    ] = False,
) -> None:
    """Convert a course log and its map to a ROS 2 MCAP (LaserScan, Odometry, TF, OccupancyGrid)."""

    def go() -> None:
        from pipeline.inputs import default_output, resolve_log_and_map
        from converters.convert import convert_log

        log_path, map_file = resolve_log_and_map(log, map_path)
        out = output if output is not None else default_output(log_path, ".mcap")
        report = convert_log(log_path, map_file, out, skip_bad_lines=skip_bad_lines)
        typer.echo(report.summary())

    _guard(go)


def main() -> None:
    """Entry point of the console script."""
    app(prog_name="mcl")


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
