"""Locate the bundled Wean Hall map and course logs shipped inside the package."""

from __future__ import annotations

from pathlib import Path

from converters.errors import InputError

_LOG_FILES: dict[str, str] = {
    "robotdata1": "robotdata1.log.gz",
    "robotdata2": "robotdata2.log.gz",
    "robotdata3": "robotdata3.log.gz",
    "robotdata4": "robotdata4.log.gz",
    "robotdata5": "robotdata5.log.gz",
    "robotdata1_kidnapped_MiaoYu1": "variants/robotdata1_kidnapped_MiaoYu1.log.gz",
}


def bundled_dir() -> Path:
    """Return the directory holding the bundled Wean data (``converters/data/wean``)."""
    return Path(__file__).resolve().parent / "data" / "wean"


def bundled_map_path() -> Path:
    """Return the path of the bundled Wean Hall map (``wean.dat.gz``)."""
    return bundled_dir() / "wean.dat.gz"


def bundled_log_names() -> list[str]:
    """Return the names of the bundled logs: robotdata1..5 and the kidnapped variant."""
    return list(_LOG_FILES)


def bundled_log_path(name: str) -> Path:
    """Return the path of the bundled log ``name``; raise InputError for an unknown name."""
    key = name.removesuffix(".gz").removesuffix(".log")
    rel = _LOG_FILES.get(key)
    if rel is None:
        known = ", ".join(_LOG_FILES)
        raise InputError(name, f"unknown bundled log (known: {known})")
    return bundled_dir() / rel


def resolve_log(name_or_path: str) -> Path:
    """Return an existing file path as is, else the bundled log of that name; else raise."""
    path = Path(name_or_path)
    if path.is_file():
        return path
    key = name_or_path.removesuffix(".gz").removesuffix(".log")
    if key in _LOG_FILES:
        return bundled_dir() / _LOG_FILES[key]
    if path.is_dir():
        raise InputError(name_or_path, "is a directory, not a log file")
    known = ", ".join(_LOG_FILES)
    raise InputError(name_or_path, f"no such file or bundled log (bundled: {known})")
