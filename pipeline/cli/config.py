"""CLI commands: config show, config write-defaults."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from pipeline.cli.common import guard

__all__ = ["config_show", "config_write_defaults", "register"]


def config_show(
    config: Annotated[
        Path | None,
        typer.Option("--config", help="Show this file's effective configuration instead."),
    ] = None,
) -> None:
    """Print the default configuration (every parameter, documented, with units)."""

    def go() -> None:
        from pipeline.config import load_config, render_config, render_defaults

        if config is None:
            typer.echo(render_defaults(), nl=False)
        else:
            title = f"The effective configuration of {config} (defaults where it is silent)."
            typer.echo(render_config(load_config(config), title=title), nl=False)

    guard(go)


def config_write_defaults(
    output: Annotated[
        Path | None,
        typer.Argument(help="Where to write (default: the shipped pipeline/default_config.toml)."),
    ] = None,
) -> None:
    """Regenerate the defaults file from the FilterConfig dataclass defaults."""

    def go() -> None:
        from pipeline.config import write_defaults

        typer.echo(f"wrote {write_defaults(output)}")

    guard(go)


def register(app: typer.Typer) -> None:
    """Add the ``config`` command group to ``app``."""
    group = typer.Typer(
        help="Filter configuration files: show or regenerate the shipped defaults.",
        no_args_is_help=True,
        rich_markup_mode=None,
    )
    group.command("show")(config_show)
    group.command("write-defaults")(config_write_defaults)
    app.add_typer(group, name="config")
