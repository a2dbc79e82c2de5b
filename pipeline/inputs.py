"""Resolve the CLI's input arguments: log names or paths, the default map and output paths."""

from __future__ import annotations

from pathlib import Path

from converters.bundled import bundled_map_path, resolve_log
from converters.errors import InputError


def resolve_log_and_map(log: str, map_path: Path | None) -> tuple[Path, Path]:
    """Return the log file (a path or bundled log name) and the map (default: bundled Wean)."""
    log_path = resolve_log(log)
    if map_path is None:
        return log_path, bundled_map_path()
    if not map_path.is_file():
        raise InputError(map_path, "no such map file")
    return log_path, map_path


def log_stem(log_path: Path) -> str:
    """Return the log's name without ``.gz`` and ``.log`` suffixes."""
    return log_path.name.removesuffix(".gz").removesuffix(".log")


def default_output(log_path: Path, suffix: str) -> Path:
    """Return ``runs/<stem><suffix>`` under the current working directory."""
    return Path.cwd() / "runs" / f"{log_stem(log_path)}{suffix}"
