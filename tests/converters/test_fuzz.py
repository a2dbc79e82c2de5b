"""Fuzz targets per reader: every mutated input gives a result or an InputError, nothing else.

Course log (through the MCAP it converts to), bee map, ROS map (YAML and PGM), MCAP and ROS
bags (rosbag2 SQLite and MCAP storage, ROS 1) written by rosbags' own writer. Small
inputs and few examples keep them fast; ``benchmarks/fuzz_cli.py`` runs the long command-line
fuzz.
"""

from __future__ import annotations

import functools
import gzip
import io
import math
import tempfile
from pathlib import Path

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from converters.bag_reader import read_bag
from converters.bee_map import read_bee_map
from converters.bundled import bundled_log_path
from converters.convert import convert_log, read_log_via_mcap
from converters.errors import InputError
from converters.mcap_reader import read_mcap
from converters.ros_map import read_ros_map, write_ros_map
from mcl.types import OccupancyGrid
from tests.converters import bag_factory as bf

FUZZ = settings(
    max_examples=40,
    deadline=3000,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
    database=None,
)

HOSTILE_TOKENS = ["1e300", "-1e300", "nan", "inf", "-1", "0", "1e40", "1e10", "-5", "abc", "",
                  "1e-300", "99999999", "100000", "1e", "0x1"]  # fmt: skip

_LOG_LINES = gzip.decompress(bundled_log_path("robotdata1").read_bytes()).decode().splitlines()[:12]


def _small_bee_map(path: Path) -> Path:
    """Write a 30 x 30 bee map (1 m cells) with a free interior; return its path."""
    values = np.zeros((30, 30))
    values[1:-1, 1:-1] = 1.0
    header = "robot_specifications->resolution 100\nglobal_map[0]: 30 30\n"
    rows = "\n".join(" ".join(f"{v:g}" for v in row) for row in values)
    path.write_text(header + rows + "\n")
    return path


def _apply(lines: list[str], edits: list[tuple[int, int, str]]) -> str:
    """Return ``lines`` with token edits (line, token, value) applied, indices wrapped."""
    out = list(lines)
    for i, k, value in edits:
        toks = out[i % len(out)].split()
        if toks:
            toks[k % len(toks)] = value
            out[i % len(out)] = " ".join(toks)
    return "\n".join(out) + "\n"


edit = st.tuples(
    st.integers(0, 100), st.integers(0, 200), st.sampled_from(HOSTILE_TOKENS) | st.text(max_size=6)
)


def _reads_or_input_error(fn: object) -> None:
    try:
        fn()  # type: ignore[operator]
    except InputError as exc:
        text = str(exc)
        assert "\n" not in text and text


@FUZZ
@given(edits=st.lists(edit, min_size=1, max_size=4), cut=st.integers(0, 10**5), gz=st.booleans())
def test_course_log_fuzz(
    tmp_path: Path, edits: list[tuple[int, int, str]], cut: int, gz: bool
) -> None:
    data = _apply(_LOG_LINES, edits).encode("utf-8", errors="replace")
    if cut < len(data) and cut % 3 == 0:
        data = data[:cut]
    log = tmp_path / ("f.log.gz" if gz else "f.log")
    log.write_bytes(gzip.compress(data)[: cut if cut % 5 == 0 and gz else None] if gz else data)
    bee = _small_bee_map(tmp_path / "m.dat")
    _reads_or_input_error(lambda: read_log_via_mcap(log, bee))
    _reads_or_input_error(lambda: convert_log(log, None, tmp_path / "o.mcap", skip_bad_lines=True))
    assert not [p for p in tmp_path.iterdir() if ".tmp" in p.name]


@FUZZ
@given(edits=st.lists(edit, min_size=1, max_size=3))
def test_bee_map_fuzz(tmp_path: Path, edits: list[tuple[int, int, str]]) -> None:
    lines = _small_bee_map(tmp_path / "base.dat").read_text().splitlines()
    path = tmp_path / "m.dat"
    path.write_text(_apply(lines, edits))
    _reads_or_input_error(lambda: read_bee_map(path))


def _ros_base(tmp: Path) -> tuple[str, bytes]:
    occ = np.ones((20, 16))
    occ[2:-2, 2:-2] = 0.0
    grid = OccupancyGrid(occ, np.zeros_like(occ, dtype=bool), 0.05, -1.0, 2.0)
    yaml = write_ros_map(grid, tmp / "base.yaml")
    return yaml.read_text(), (tmp / "base.pgm").read_bytes()


@FUZZ
@given(
    key=st.sampled_from(
        ["image", "resolution", "origin", "negate", "occupied_thresh", "free_thresh", "mode"]
    ),
    value=st.sampled_from(
        [*HOSTILE_TOKENS, "[nan, 0, 0]", "[0, 0]", "[1e300, 0, 0]", "d", "base.pgm", "2.0", "scale"]
    ),
    pixel_edits=st.lists(st.tuples(st.integers(0, 10**4), st.integers(0, 255)), max_size=6),
    cut=st.integers(0, 400),
)
def test_ros_map_fuzz(
    tmp_path: Path, key: str, value: str, pixel_edits: list[tuple[int, int]], cut: int
) -> None:
    yaml, pgm = _ros_base(tmp_path)
    (tmp_path / "d").mkdir(exist_ok=True)
    lines = [f"{key}: {value}" if ln.startswith(f"{key}:") else ln for ln in yaml.splitlines()]
    (tmp_path / "m.yaml").write_text("\n".join(lines) + "\n")
    b = bytearray(pgm)
    for pos, v in pixel_edits:
        b[pos % len(b)] = v
    if cut % 4 == 0:
        b = b[:cut]
    (tmp_path / "base.pgm").write_bytes(bytes(b))
    try:
        grid = read_ros_map(tmp_path / "m.yaml")
    except InputError as exc:
        assert "\n" not in str(exc)
        return
    assert math.isfinite(grid.resolution_m) and grid.resolution_m > 0
    assert np.isfinite(grid.occupancy).all()


def _small_mcap(tmp: Path) -> bytes:
    log = tmp / "s.log"
    log.write_text("\n".join(_LOG_LINES) + "\n")
    out = tmp / "s.mcap"
    convert_log(log, _small_bee_map(tmp / "m.dat"), out)
    return out.read_bytes()


@FUZZ
@given(
    flips=st.lists(st.tuples(st.integers(0, 10**6), st.integers(0, 255)), max_size=12),
    cut=st.integers(0, 10**6),
)
def test_mcap_fuzz(tmp_path: Path, flips: list[tuple[int, int]], cut: int) -> None:
    data = bytearray(_small_mcap(tmp_path))
    for pos, v in flips:
        data[pos % len(data)] = v
    if cut % 3 == 0:
        data = data[: cut % len(data)]
    _reads_or_input_error(lambda: read_mcap(io.BytesIO(bytes(data)), require_map=True))


@functools.cache
def _small_bag(kind: str) -> bytes:
    """Return the bytes of a small bag (storage file) of ``kind`` with every topic read."""
    msgs = [bf.tf("/tf_static", 0, [("base_link", "laser", (0.2, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0))])]
    msgs.append(bf.grid("/map", 0, np.zeros((4, 5), dtype=np.int8), 0.05, (0.0, 0.0)))
    for k in range(6):
        t = (k + 1) * 10**8
        msgs.append(bf.odom("/odom", t, "odom", "base_link", 0.1 * k, 0.0, 0.05 * k))
        msgs.append(bf.scan("/scan", t + 5 * 10**7, "laser", [1.0, float("inf"), 2.0, 0.0]))
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / ("b.bag" if kind == "rosbag1" else "b")
        bf.write_bag(path, msgs, kind=kind)
        return (path if kind == "rosbag1" else bf.storage_file(path)).read_bytes()


@FUZZ
@given(
    kind=st.sampled_from(["sqlite3", "mcap", "rosbag1"]),
    flips=st.lists(st.tuples(st.integers(0, 10**6), st.integers(0, 255)), max_size=8),
    cut=st.integers(0, 10**6),
)
def test_bag_fuzz(tmp_path: Path, kind: str, flips: list[tuple[int, int]], cut: int) -> None:
    data = bytearray(_small_bag(kind))
    for pos, v in flips:
        data[pos % len(data)] = v
    if cut % 3 == 0:
        data = data[: cut % len(data)]
    path = tmp_path / {"sqlite3": "f.db3", "mcap": "f.mcap", "rosbag1": "f.bag"}[kind]
    path.write_bytes(bytes(data))
    try:
        log = read_bag(path)
    except InputError as exc:
        assert "\n" not in str(exc) and str(exc).startswith(str(path))
        return
    assert len(log.scans) > 0 and log.scans.angle_increment_rad > 0
