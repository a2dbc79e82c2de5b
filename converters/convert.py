"""Convert a course log or a ROS bag, and a map, into a ROS 2 MCAP file, atomically."""

from __future__ import annotations

import dataclasses
import io
import os
import time
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from converters.atomic import atomic_path, check_output_paths
from converters.course_log import LogSummary, ReadStats, iter_records, summarize_log
from converters.errors import InputError
from converters.maps import load_map, read_map
from converters.mcap_reader import McapLog, read_mcap
from converters.mcap_writer import write_mcap, write_sequences_mcap
from mcl.types import OccupancyGrid

if TYPE_CHECKING:
    from converters.bag_reader import BagOptions


@dataclass(frozen=True)
class ConvertReport:
    """The outcome of one conversion."""

    log_path: Path
    out_path: Path
    n_odometry: int
    n_scans: int
    n_skipped: int
    seconds: float
    size_bytes: int = 0
    laser_offset: tuple[float, float, float] | None = None
    warnings: tuple[str, ...] = ()  # one line each: the map's and the bag's

    def summary(self) -> str:
        """Return a one-line human summary of the conversion."""
        name = self.log_path.name.removesuffix(".gz").removesuffix(".log")
        text = (
            f"{name}: {self.n_odometry} odometry + {self.n_scans} scans -> {self.out_path} "
            f"({self.size_bytes / 1e6:.1f} MB, {self.seconds:.2f} s)"
        )
        if self.n_skipped:
            text += f"; skipped {self.n_skipped} bad line{'s' if self.n_skipped != 1 else ''}"
        return text


def _check_summary(log_path: Path, summary: LogSummary) -> None:
    """Raise InputError if the log has nothing to localize on (no scans, or no range > 0)."""
    if summary.n_laser == 0:
        raise InputError(log_path, "no laser scans (L lines) in the log")
    if summary.n_odometry == 0:
        raise InputError(log_path, "no odometry (O lines) in the log")
    if not summary.range_max_m > 0:
        raise InputError(log_path, "every range reading is 0 or a max reading")


def convert_log(
    log_path: str | os.PathLike[str],
    map_path: str | os.PathLike[str] | None,
    out_path: str | os.PathLike[str],
    *,
    skip_bad_lines: bool = False,
) -> ConvertReport:
    """Convert ``log_path`` (+ the map, if any) to the MCAP ``out_path``; no partial output."""
    start = time.perf_counter()
    log_path, out_path = Path(log_path), Path(out_path)
    check_output_paths(
        {"-o": out_path}, (log_path, Path(map_path) if map_path is not None else None)
    )
    read = load_map(map_path) if map_path is not None else None
    grid = read.grid if read is not None else None
    summary = summarize_log(log_path, skip_bad_lines=skip_bad_lines)
    _check_summary(log_path, summary)
    laser_offset = summary.constant_laser_offset()
    stats = ReadStats()
    with atomic_path(out_path) as tmp, tmp.open("wb") as out:
        written = write_mcap(
            out,
            iter_records(log_path, skip_bad_lines=skip_bad_lines, stats=stats),
            grid,
            range_max_m=summary.range_max_m,
            laser_offset=laser_offset,
            metadata={
                "source_log": log_path.name,
                "source_map": Path(map_path).name if map_path is not None else "",
                "skipped_lines": str(summary.n_skipped),
            },
        )
    return ConvertReport(
        log_path=log_path,
        out_path=out_path,
        n_odometry=written.n_odometry,
        n_scans=written.n_scans,
        n_skipped=stats.n_skipped,
        seconds=time.perf_counter() - start,
        size_bytes=out_path.stat().st_size,
        laser_offset=laser_offset,
        warnings=read.warnings if read is not None else (),
    )


def read_log_via_mcap(
    log_path: str | os.PathLike[str], map_path: str | os.PathLike[str]
) -> McapLog:
    """Convert a course log and its map to MCAP in memory and read it back (the one path)."""
    log_path = Path(log_path)
    summary = summarize_log(log_path)
    _check_summary(log_path, summary)
    buf = io.BytesIO()
    write_mcap(
        buf, iter_records(log_path), read_map(map_path), range_max_m=summary.range_max_m,
        laser_offset=summary.constant_laser_offset(),
    )  # fmt: skip
    buf.seek(0)
    return read_mcap(buf, require_map=True)


def convert_bag(
    bag_path: str | os.PathLike[str],
    map_path: str | os.PathLike[str] | None,
    out_path: str | os.PathLike[str],
    options: BagOptions | None = None,
) -> ConvertReport:
    """Convert a ROS bag (+ ``map_path``, else its /map) to the filter's MCAP; no partial output.

    The MCAP holds what the filter reads: the scans (beams in increasing angle, REP 117
    readings resolved), odometry, each scan's odometry pose and laser pose on /tf, and the map.
    """
    start = time.perf_counter()
    bag_path, out_path = Path(bag_path), Path(out_path)
    check_output_paths(
        {"-o": out_path}, (bag_path, Path(map_path) if map_path is not None else None)
    )
    log, grid, warnings = read_bag_with_map(bag_path, map_path, options)
    with atomic_path(out_path) as tmp, tmp.open("wb") as out:
        written = write_sequences_mcap(
            out, log.scans, log.odometry, grid,
            metadata={
                "source_log": bag_path.name,
                "source_map": Path(map_path).name if map_path is not None else "",
            },
        )  # fmt: skip
    return ConvertReport(
        log_path=bag_path,
        out_path=out_path,
        n_odometry=written.n_odometry,
        n_scans=written.n_scans,
        n_skipped=0,
        seconds=time.perf_counter() - start,
        size_bytes=out_path.stat().st_size,
        warnings=warnings,
    )


def read_bag_with_map(
    bag_path: str | os.PathLike[str],
    map_path: str | os.PathLike[str] | None,
    options: BagOptions | None = None,
) -> tuple[McapLog, OccupancyGrid | None, tuple[str, ...]]:
    """Return a bag's log, its map and the warnings of both (the map's first).

    The map is ``map_path`` when given (the bag's own /map is then not read), else the
    bag's /map (None without one).
    """
    from converters.bag_reader import BagOptions, read_bag

    options = options if options is not None else BagOptions()
    if map_path is not None:
        options = dataclasses.replace(options, map_topic=None)
    log = read_bag(bag_path, options)
    if map_path is None:
        return log, log.grid, log.warnings
    read = load_map(map_path)
    return log, read.grid, (*read.warnings, *log.warnings)
