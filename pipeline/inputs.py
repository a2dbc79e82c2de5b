"""Resolve and read a run's input: a bundled log name, a course log or a ROS bag.

A bag (ROS 2 folder, .db3 or .mcap; ROS 1 .bag) is read with ``converters.bag_reader``. A
bundled log name or a course log is converted to a ROS 2 MCAP (in a temporary folder) and
read back the same way, so running a course log and running its converted MCAP give the same
result.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

from converters.bag_assembly import BagOptions
from converters.bundled import bundled_map_path, resolve_log
from converters.errors import InputError
from converters.mcap_reader import McapLog
from mcl.types import OccupancyGrid, ScanSequence

__all__ = [
    "BagOptions",
    "LoadedInput",
    "check_no_bag_options",
    "default_output",
    "input_kind",
    "input_stem",
    "load_input",
    "resolve_log_and_map",
]


def resolve_log_and_map(log: str, map_path: Path | None) -> tuple[Path, Path]:
    """Return the log file (a path or bundled log name) and the map (default: bundled Wean)."""
    log_path = resolve_log(log)
    if map_path is None:
        return log_path, bundled_map_path()
    if not map_path.is_file():
        raise InputError(map_path, "no such map file")
    return log_path, map_path


def default_output(log_path: Path, suffix: str) -> Path:
    """Return ``runs/<stem><suffix>`` under the current working directory."""
    return Path.cwd() / "runs" / f"{input_stem(log_path)}{suffix}"


def input_stem(path: Path) -> str:
    """Return a log's name without ``.gz``, ``.log``, ``.mcap``, ``.db3`` and ``.bag`` suffixes
    (a rosbag2 folder's name for its ``metadata.yaml``)."""
    if path.name in ("", ".", ".."):
        path = path.resolve()
    if path.name == "metadata.yaml":
        path = path.resolve().parent
    name = path.name
    for suffix in (".gz", ".log", ".mcap", ".db3", ".bag"):
        name = name.removesuffix(suffix)
    return name


@dataclass(frozen=True)
class LoadedInput:
    """The run's input: scans, odometry and map, read from a bag or a converted course log.

    ``mcap_path`` is the file the run read for a course log (a temporary conversion in the
    caller's work folder) or an MCAP input; None for other bags. ``warnings`` are one line
    each, about the map (e.g. unknown pixels read as free) and the log (e.g. invalid beams).
    """

    name: str
    kind: str  # "bundled", "course_log" or a bag kind ("rosbag2", "db3", "mcap", "rosbag1")
    source: Path
    mcap_path: Path | None
    log: McapLog
    scans: ScanSequence
    grid: OccupancyGrid
    seconds: float
    warnings: tuple[str, ...] = ()


_BAG_SUFFIXES = {".db3": "a rosbag2 SQLite file", ".mcap": "an MCAP file", ".bag": "a ROS 1 bag"}
_EXPECTED = (
    "expected a course log (text, .log or .log.gz), a ROS 2 bag (a rosbag2 folder with "
    "metadata.yaml, a .db3 or an .mcap) or a ROS 1 .bag"
)


def _looks_like_text(path: Path) -> bool:
    """Return whether ``path`` is gzip or starts like a text file (a course log)."""
    from converters._open import GZIP_MAGIC

    try:
        with open(path, "rb") as f:
            head = f.read(512)
    except OSError:
        return True  # let the course-log reader name the problem
    if head[:2] == GZIP_MAGIC:
        return True
    try:
        head.decode("ascii")
    except UnicodeDecodeError:
        return False
    return b"\x00" not in head


def input_kind(path: Path) -> str:
    """Return the kind of an existing input path: a bag kind or "course_log".

    Raise InputError for a folder that is not a rosbag2 folder and a file that is none of the
    supported kinds.
    """
    from converters.bag_reader import bag_kind

    kind = bag_kind(path)
    if kind is not None:
        return kind
    if path.is_dir():
        raise InputError(
            path, f"is a folder without metadata.yaml, not a rosbag2 folder; {_EXPECTED}"
        )
    what = _BAG_SUFFIXES.get(path.suffix.lower())
    if what is not None:
        raise InputError(path, f"is not {what} (damaged, truncated or misnamed?); {_EXPECTED}")
    if not _looks_like_text(path):
        raise InputError(path, f"is not a supported log (binary data); {_EXPECTED}")
    return "course_log"


_BAG_FLAGS = {
    "scan_topic": "--scan-topic", "odom_topic": "--odom-topic", "odom_frame": "--odom-frame",
    "base_frame": "--base-frame",
}  # fmt: skip


def check_no_bag_options(topics: BagOptions) -> None:
    """Raise InputError naming the first topic or frame option given for a course log."""
    for name, flag in _BAG_FLAGS.items():
        if getattr(topics, name) is not None:
            raise InputError(flag, "applies to ROS bags only, not to course logs")


def load_input(
    spec: str, map_path: Path | None, workdir: Path, topics: BagOptions | None = None
) -> LoadedInput:
    """Return the input ``spec`` (bundled name, course log or bag) with its map.

    A bag (rosbag2 folder, .db3, .mcap, ROS 1 .bag) is read with its topics and frames found
    on their own unless ``topics`` names them; its ``/map`` is read unless ``map_path`` is
    given. A course log (the topic and frame options are refused for it) is converted into
    ``workdir`` with its map (``map_path`` or the bundled Wean map) on ``/map`` and read back,
    so that a course log and its MCAP give the same run.
    """
    from converters.bag_reader import read_bag
    from converters.convert import convert_log, read_bag_with_map

    start = time.perf_counter()
    topics = topics if topics is not None else BagOptions()
    path = Path(spec)
    kind = input_kind(path) if path.exists() else "bundled"
    if kind not in ("bundled", "course_log"):
        if map_path is not None and not map_path.is_file():
            raise InputError(map_path, "no such map file")
        log, bag_grid, warnings = read_bag_with_map(path, map_path, topics)
        if bag_grid is None:
            raise InputError(path, "the bag has no /map topic; give the map with --map")
        grid = bag_grid
        source, mcap_path = path, (path if kind == "mcap" else None)
    else:
        check_no_bag_options(topics)
        source = resolve_log(spec)
        log_path, map_file = resolve_log_and_map(spec, map_path)
        mcap_path = workdir / f"{input_stem(log_path)}.mcap"
        warnings = convert_log(log_path, map_file, mcap_path).warnings
        try:
            log = read_bag(mcap_path, BagOptions(require_map=True))
        except InputError as exc:  # name the user's log, not the temporary conversion
            raise InputError(log_path, exc.problem) from None
        assert log.grid is not None
        grid = log.grid
        warnings = (*warnings, *log.warnings)
    return LoadedInput(
        name=input_stem(source),
        kind=kind,
        source=source,
        mcap_path=mcap_path,
        log=log,
        scans=log.scans,
        grid=grid,
        seconds=time.perf_counter() - start,
        warnings=tuple(dict.fromkeys(warnings)),
    )
