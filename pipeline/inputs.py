"""Resolve and read a run's input: a bundled log name, a course log or a ROS 2 MCAP.

The one input path: a bundled log name or a course log is converted to a ROS 2 MCAP (in a
temporary folder) and every input is then read with ``converters.mcap_reader.read_mcap``, so
running a course log and running its converted MCAP give the same result.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

from converters.bundled import bundled_map_path, resolve_log
from converters.errors import InputError
from converters.mcap_reader import McapLog
from mcl.types import OccupancyGrid, ScanSequence

__all__ = [
    "LoadedInput",
    "default_output",
    "input_stem",
    "is_mcap",
    "load_input",
    "log_stem",
    "resolve_log_and_map",
]

_MCAP_MAGIC = b"\x89MCAP"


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


def is_mcap(path: Path) -> bool:
    """Return whether ``path`` starts with the MCAP magic bytes."""
    try:
        with open(path, "rb") as f:
            return f.read(len(_MCAP_MAGIC)) == _MCAP_MAGIC
    except OSError:
        return False


def input_stem(path: Path) -> str:
    """Return a log's name without ``.gz``, ``.log`` and ``.mcap`` suffixes."""
    name = path.name
    for suffix in (".gz", ".log", ".mcap"):
        name = name.removesuffix(suffix)
    return name


@dataclass(frozen=True)
class LoadedInput:
    """The run's input, read from an MCAP (converted from a course log where needed).

    ``mcap_path`` is the MCAP the run read; for a course log it is a temporary conversion in
    the caller's work folder.
    """

    name: str
    kind: str  # "bundled", "course_log" or "mcap"
    source: Path
    mcap_path: Path
    log: McapLog
    scans: ScanSequence
    grid: OccupancyGrid
    seconds: float


def load_input(
    spec: str,
    map_path: Path | None,
    workdir: Path,
    scan_topic: str = "/scan",
    odom_topic: str = "/odom",
) -> LoadedInput:
    """Return the input ``spec`` (bundled name, course log or MCAP) read from an MCAP.

    ``scan_topic`` / ``odom_topic`` name the LaserScan and Odometry topics of a foreign bag
    (our own conversions use the defaults). A course log is converted into ``workdir`` with
    its map (``map_path`` or the bundled Wean map) on ``/map``. An MCAP's own ``/map`` is
    used unless ``map_path`` is given.
    """
    from converters.convert import convert_log
    from converters.maps import read_map
    from converters.mcap_reader import read_mcap

    start = time.perf_counter()
    path = Path(spec)
    if path.is_file() and is_mcap(path):
        if map_path is not None and not map_path.is_file():
            raise InputError(map_path, "no such map file")
        log = read_mcap(path, scan_topic=scan_topic, odom_topic=odom_topic)
        grid = read_map(map_path) if map_path is not None else log.grid
        if grid is None:
            raise InputError(path, "the MCAP has no /map; give one with --map")
        kind, source, mcap_path = "mcap", path, path
    else:
        kind = "course_log" if path.is_file() else "bundled"
        source = resolve_log(spec)
        log_path, map_file = resolve_log_and_map(spec, map_path)
        mcap_path = workdir / f"{input_stem(log_path)}.mcap"
        convert_log(log_path, map_file, mcap_path)
        try:
            log = read_mcap(mcap_path, require_map=True)
        except InputError as exc:  # name the user's log, not the temporary conversion
            raise InputError(log_path, exc.problem) from None
        assert log.grid is not None
        grid = log.grid
    return LoadedInput(
        name=input_stem(source),
        kind=kind,
        source=source,
        mcap_path=mcap_path,
        log=log,
        scans=log.scans,
        grid=grid,
        seconds=time.perf_counter() - start,
    )
