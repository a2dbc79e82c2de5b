"""CLI commands: cache info, cache clear (the prepared ray-casting maps on disk)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from pipeline.cli.common import guard

__all__ = ["cache_clear", "cache_info", "register"]

CacheDirOption = Annotated[
    Path | None,
    typer.Option("--cache-dir", help="The cache folder (default: $MCL_CACHE_DIR, else "
                 "~/.cache/wean-mcl)."),
]  # fmt: skip


def cache_info(cache_dir: CacheDirOption = None) -> None:
    """Print the cache folder, its size cap and every entry, least recently used first."""

    def go() -> None:
        import time

        from pipeline.cache import cache_max_bytes, default_cache_dir, list_entries

        root = cache_dir if cache_dir is not None else default_cache_dir()
        entries = list_entries(root)
        total = sum(e.nbytes for e in entries)
        typer.echo(
            f"cache {root}: {len(entries)} entries, {total / 1e6:.1f} MB of "
            f"{cache_max_bytes() / 1e6:.0f} MB (MCL_CACHE_MAX_MB)"
        )
        for e in entries:
            used = time.strftime("%Y-%m-%d %H:%M:%S", time.localtime(e.last_used_s))
            typer.echo(f"  {e.path.name}  {e.kind}  {e.nbytes / 1e6:.1f} MB  last used {used}")

    guard(go)


def cache_clear(cache_dir: CacheDirOption = None) -> None:
    """Remove every cache entry (they are rebuilt when next needed)."""

    def go() -> None:
        from pipeline.cache import clear_cache, default_cache_dir

        root = cache_dir if cache_dir is not None else default_cache_dir()
        n, nbytes = clear_cache(root)
        typer.echo(f"removed {n} entries ({nbytes / 1e6:.1f} MB) from {root}")

    guard(go)


def register(app: typer.Typer) -> None:
    """Add the ``cache`` command group to ``app``."""
    group = typer.Typer(
        help="The disk cache of range tables and CDDTs: show or clear it.",
        no_args_is_help=True,
        rich_markup_mode=None,
    )
    group.command("info")(cache_info)
    group.command("clear")(cache_clear)
    app.add_typer(group, name="cache")
