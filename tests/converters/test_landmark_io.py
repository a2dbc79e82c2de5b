"""Landmark map files and landmark MCAPs: round trips, independent decoders, one-line errors."""

from __future__ import annotations

import io
import math
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

from converters import landmark_mcap as lm
from converters.errors import InputError
from converters.landmark_map import (
    dump_landmark_map,
    format_landmark_map,
    loads_landmark_map,
    read_landmark_map,
    write_landmark_map,
)
from mcl.landmarks.map import LandmarkMap, LandmarkSequence
from mcl.sim.landmarks import LandmarkScenarioParams, simulate_landmarks
from mcl.types import OccupancyGrid


def small_map(with_grid: bool = True) -> LandmarkMap:
    grid = None
    if with_grid:
        occ = np.zeros((6, 4))
        occ[0, :] = occ[-1, :] = 1.0
        occ[3, 2] = 1.0  # the cell of landmark 7
        unknown = np.zeros((6, 4), dtype=bool)
        unknown[5, 3] = True
        occ[unknown] = 1.0
        grid = OccupancyGrid(occ, unknown, 0.5, -1.0, 2.0)
    xy = np.array([[0.75, 3.25], [1.1 / 3.0, 2.2], [-0.9, 2.1]])
    return LandmarkMap.from_positions(xy, ids=np.array([7, 2, 40]), grid=grid)


def assert_same_map(a: LandmarkMap, b: LandmarkMap) -> None:
    np.testing.assert_array_equal(a.ids, b.ids)
    np.testing.assert_array_equal(a.x_m, b.x_m)
    np.testing.assert_array_equal(a.y_m, b.y_m)
    assert (a.grid is None) == (b.grid is None)
    if a.grid is not None and b.grid is not None:
        np.testing.assert_array_equal(a.grid.occupancy, b.grid.occupancy)
        np.testing.assert_array_equal(a.grid.unknown, b.grid.unknown)
        assert (a.grid.resolution_m, a.grid.origin_x_m, a.grid.origin_y_m) == (
            b.grid.resolution_m, b.grid.origin_x_m, b.grid.origin_y_m,
        )  # fmt: skip


@pytest.mark.parametrize("with_grid", [True, False])
def test_map_file_round_trip_through_bytesio(with_grid: bool) -> None:
    lmap = small_map(with_grid)
    buf = io.BytesIO()
    dump_landmark_map(lmap, buf)
    buf.seek(0)
    assert_same_map(read_landmark_map(buf), lmap)


def test_map_file_layout_is_as_documented(tmp_path: Path) -> None:
    text = format_landmark_map(small_map())
    lines = [ln for ln in text.splitlines() if not ln.startswith("#")]
    assert lines[0] == "mcl-landmark-map 1"
    assert lines[1] == "landmark 7 0.75 3.25"
    assert lines[4] == "grid 0.5 -1.0 2.0 6 4"
    # Top row (iy = 3) first, x to the right; '?' unknown; 'L' obstacle cells with a landmark.
    assert lines[5:] == ["row #....?", "row #..L.#", "row #....#", "row L....#"]
    path = write_landmark_map(tmp_path / "m.txt", small_map(), comments=["a test map"])
    assert path.read_text().startswith("# a test map\n")
    assert_same_map(read_landmark_map(path), small_map())


def test_landmark_cells_without_a_listed_landmark_become_landmarks() -> None:
    text = "mcl-landmark-map 1\nlandmark 3 0.05 0.05\ngrid 0.1 0 0 3 2\nrow L1L\nrow L00\n"
    lmap = loads_landmark_map(text)
    # Cell (0, 0) holds landmark 3 already; the other L cells add ids 4, 5 (top row first).
    assert lmap.ids.tolist() == [3, 4, 5]
    np.testing.assert_allclose(lmap.x_m, [0.05, 0.05, 0.25])
    np.testing.assert_allclose(lmap.y_m, [0.05, 0.15, 0.15])
    assert lmap.grid is not None
    assert lmap.grid.occupancy.T.tolist() == [[1.0, 1.0, 1.0], [1.0, 0.0, 1.0]]


@pytest.mark.parametrize(
    ("text", "line", "problem"),
    [
        ("", 1, "empty file"),
        ("landmark 0 1 2\n", 1, "expected 'mcl-landmark-map 1' first"),
        ("mcl-landmark-map 2\n", 1, "unsupported version"),
        ("mcl-landmark-map 1\n# c\nlandmark 0 1\n", 3, "landmark needs ID X_M Y_M"),
        ("mcl-landmark-map 1\nlandmark a 1 2\n", 2, "not an integer"),
        ("mcl-landmark-map 1\nlandmark 0 1 nan\n", 2, "must be finite"),
        ("mcl-landmark-map 1\nlandmark 0 1 x\n", 2, "not a number"),
        ("mcl-landmark-map 1\nlandmark 1 1 2\nlandmark 1 3 4\n", 3, "already used on line 2"),
        ("mcl-landmark-map 1\nlandmark -1 1 2\n", 2, "must be >= 0"),
        ("mcl-landmark-map 1\ngrid 0.1 0 0 2 1\nrow ...\n", 3, "row has 3 cells"),
        ("mcl-landmark-map 1\ngrid 0.1 0 0 2 1\nrow .x\n", 3, "unknown cell character 'x'"),
        ("mcl-landmark-map 1\ngrid 0.1 0 0 2 2\nrow ..\n", 3, "needs 2 rows"),
        ("mcl-landmark-map 1\ngrid 0.1 0 0 2 2\nrow ..\nlandmark 0 1 1\n", 4, "1 more 'row'"),
        ("mcl-landmark-map 1\ngrid 0 0 0 2 2\n", 2, "resolution_m must be > 0"),
        ("mcl-landmark-map 1\nrow ..\n", 2, "a row before any grid"),
        ("mcl-landmark-map 1\nlandmarks 0 1 1\n", 2, "unknown directive 'landmarks'"),
        ("mcl-landmark-map 1\n", 1, "no landmarks and no grid"),
    ],
)
def test_bad_map_files_give_one_line_errors(text: str, line: int, problem: str) -> None:
    with pytest.raises(InputError) as exc:
        loads_landmark_map(text)
    msg = str(exc.value)
    assert "\n" not in msg
    assert msg.startswith(f"<string>:{line}: "), msg
    assert problem in msg


def test_map_file_errors_name_the_file(tmp_path: Path) -> None:
    bad = tmp_path / "bad.txt"
    bad.write_bytes(b"mcl-landmark-map 1\nlandmark 0 \xff 1\n")
    with pytest.raises(InputError, match=r"bad\.txt:2: not UTF-8 text"):
        read_landmark_map(bad)
    with pytest.raises(InputError, match=r"missing\.txt: no such file"):
        read_landmark_map(tmp_path / "missing.txt")


# --- MCAP ------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def scenario_bytes() -> tuple[LandmarkMap, LandmarkSequence, bytes]:
    params = LandmarkScenarioParams(n_steps=12, with_bearing=True, max_range_m=7.0)
    sc = simulate_landmarks(params, np.random.default_rng(2))
    buf = io.BytesIO()
    stats = lm.write_landmark_mcap(buf, sc.landmarks, sc.sequence, metadata={"seed": "2"})
    assert stats.n_steps == 12 and stats.n_measurements == int(sc.sequence.start[-1])
    assert stats.n_messages == 2 + 4 * 12  # landmark map, grid; odom, tf, ranges, truth
    return sc.landmarks, sc.sequence, buf.getvalue()


def test_mcap_round_trip_through_bytesio(
    scenario_bytes: tuple[LandmarkMap, LandmarkSequence, bytes],
) -> None:
    lmap, seq, data = scenario_bytes
    log = lm.read_landmark_mcap(io.BytesIO(data))
    got = log.sequence
    assert log.n_unknown_ids == 0
    assert set(log.topics) == {"/landmarks", "/landmark_map", "/map", "/odom", "/tf",
                               "/ground_truth"}  # fmt: skip
    assert_same_map(log.landmarks, lmap)
    np.testing.assert_array_equal(got.t_ns, seq.t_ns)
    np.testing.assert_array_equal(got.start, seq.start)
    np.testing.assert_array_equal(got.ids, seq.ids)
    # Ranges and bearings travel as float32; poses as float64 with a yaw quaternion.
    np.testing.assert_array_equal(got.range_m, seq.range_m.astype(np.float32))
    np.testing.assert_array_equal(got.bearing_rad, seq.bearing_rad.astype(np.float32))
    np.testing.assert_allclose(got.odom, seq.odom, atol=1e-12)
    assert got.truth is not None and seq.truth is not None
    np.testing.assert_allclose(got.truth, seq.truth, atol=1e-12)


def test_mcap_decodes_with_independent_readers(
    scenario_bytes: tuple[LandmarkMap, LandmarkSequence, bytes],
) -> None:
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    lmap, seq, data = scenario_bytes
    reader = make_reader(io.BytesIO(data), decoder_factories=[DecoderFactory()])
    rows = list(reader.iter_decoded_messages(topics=["/landmarks", "/landmark_map"]))
    ranges = [m for _s, c, _m, m in rows if c.topic == "/landmarks"]
    maps = [m for _s, c, _m, m in rows if c.topic == "/landmark_map"]
    assert len(ranges) == len(seq) and len(maps) == 1
    assert list(maps[0].ids) == lmap.ids.tolist() and list(maps[0].x_m) == lmap.x_m.tolist()
    ids, r, _b = seq.measurement(5)
    assert list(ranges[5].ids) == ids.tolist()
    np.testing.assert_allclose(ranges[5].range_m, r, rtol=1e-6)
    assert ranges[5].header.frame_id == "base_link"
    # rosbags builds its own codec from our message definition text.
    store = get_typestore(Stores.ROS2_HUMBLE)
    text = lm.LANDMARK_RANGES_MSGDEF.split("=" * 80)[0]
    store.register(get_types_from_msg(text, lm.LANDMARK_RANGES))
    raw = [m for _s, c, m in make_reader(io.BytesIO(data)).iter_messages(topics=["/landmarks"])]
    msg = store.deserialize_cdr(raw[5].data, lm.LANDMARK_RANGES)
    np.testing.assert_array_equal(msg.ids, ids)
    np.testing.assert_allclose(msg.bearing_rad, seq.measurement(5)[2], rtol=1e-6)


def test_range_only_messages_carry_no_bearings() -> None:
    data = lm.encode_landmark_ranges(
        1_500_000_000, "base_link", np.array([3, 1]), np.array([2.5, 4.0]), None
    )
    t, frame, ids, r, b = lm.decode_landmark_ranges(data)
    assert (t, frame, ids.tolist(), r.tolist()) == (1_500_000_000, "base_link", [3, 1], [2.5, 4.0])
    assert np.isnan(b).all() and b.shape == (2,)
    empty = lm.encode_landmark_ranges(0, "base_link", np.zeros(0), np.zeros(0), None)
    assert lm.decode_landmark_ranges(empty)[2].shape == (0,)


def test_has_landmark_topic_and_missing_topics(
    tmp_path: Path, scenario_bytes: tuple[LandmarkMap, LandmarkSequence, bytes]
) -> None:
    _lmap, _seq, data = scenario_bytes
    good = tmp_path / "lm.mcap"
    good.write_bytes(data)
    assert lm.has_landmark_topic(good)
    text = tmp_path / "not.mcap"
    text.write_text("hello")
    assert not lm.has_landmark_topic(text) and not lm.has_landmark_topic(tmp_path / "nope")
    with pytest.raises(InputError, match=r"no messages on topic /ranges \(topics present: "):
        lm.read_landmark_mcap(good, landmark_topic="/ranges")
    with pytest.raises(InputError, match=r"not\.mcap: not a readable landmark MCAP"):
        lm.read_landmark_mcap(text)


def test_odometry_is_interpolated_between_stamps() -> None:
    lmap = small_map(with_grid=False)
    seq = LandmarkSequence(
        t_ns=np.array([0, 10, 20], dtype=np.int64), odom=np.array([[0, 0, 0], [1, 0, 0],
                                                                  [2, 0, math.pi / 2]]),
        start=np.array([0, 1, 1, 2]), ids=np.array([7, 2]), range_m=np.array([1.0, 2.0]),
        bearing_rad=np.full(2, np.nan),
    )  # fmt: skip
    buf = io.BytesIO()
    lm.write_landmark_mcap(buf, lmap, seq)
    got = lm.read_landmark_mcap(io.BytesIO(buf.getvalue())).sequence
    np.testing.assert_allclose(got.odom, seq.odom, atol=1e-12)
    assert got.truth is None and got.counts.tolist() == [1, 0, 1]


def test_a_landmark_mcap_without_landmarks_or_grid_is_an_error() -> None:
    empty = LandmarkMap(np.zeros(0), np.zeros(0), np.zeros(0, dtype=np.int64))
    seq = LandmarkSequence(
        t_ns=np.array([0], dtype=np.int64), odom=np.zeros((1, 3)), start=np.array([0, 0]),
        ids=np.zeros(0, dtype=np.int64), range_m=np.zeros(0), bearing_rad=np.zeros(0),
    )  # fmt: skip
    buf = io.BytesIO()
    lm.write_landmark_mcap(buf, empty, seq)
    with pytest.raises(InputError, match="/landmark_map: no landmarks and no /map"):
        lm.read_landmark_mcap(io.BytesIO(buf.getvalue()))
