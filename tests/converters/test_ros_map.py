"""Tests for converters.ros_map and converters.png: map_server's rules, images, YAML, writing."""

from __future__ import annotations

import io
import math
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from converters.errors import InputError
from converters.maps import load_map, read_map
from converters.ros_map import load_ros_map, read_ros_map, write_ros_map
from mcl.types import OccupancyGrid
from tests.converters.conftest import wean_grid

U = math.nan  # expected occupancy of an unknown cell

# One row of pixels and the cells map_server makes of them, by its formulas:
# occ = (255 - v) / 255 (negate 0) or v / 255 (negate 1); thresholds 0.65 / 0.196.
ROW = [0, 89, 90, 204, 205, 206, 255]
OCC = [(255 - v) / 255 for v in ROW]  # 1, .651, .647, .200, .196078, .192, 0
EXPECTED = {
    # trinary: occ > 0.65 occupied (1), occ < 0.196 free (0), else unknown
    ("trinary", 0): [1.0, 1.0, U, U, U, 0.0, 0.0],
    ("trinary", 1): [0.0, U, U, 1.0, 1.0, 1.0, 1.0],
    # scale: between the thresholds (occ - 0.196) / (0.65 - 0.196); no alpha: never unknown
    ("scale", 0): [
        1.0,
        1.0,
        (OCC[2] - 0.196) / 0.454,
        (OCC[3] - 0.196) / 0.454,
        (OCC[4] - 0.196) / 0.454,
        0.0,
        0.0,
    ],
    ("scale", 1): [
        0.0,
        (89 / 255 - 0.196) / 0.454,
        (90 / 255 - 0.196) / 0.454,
        1.0,
        1.0,
        1.0,
        1.0,
    ],
    # raw: the pixel is the percentage when 0..100, else unknown; negate ignored (Nav2)
    ("raw", 0): [0.0, 0.89, 0.90, U, U, U, U],
    ("raw", 1): [0.0, 0.89, 0.90, U, U, U, U],
}


def write_yaml(tmp_path: Path, body: str, name: str = "map.yaml") -> Path:
    path = tmp_path / name
    path.write_text(body)
    return path


def pgm(tmp_path: Path, rows: list[list[int]], name: str = "m.pgm") -> str:
    """Write an 8-bit P5 PGM from rows (top first); return its name."""
    data = bytes(v for row in rows for v in row)
    (tmp_path / name).write_bytes(f"P5\n{len(rows[0])} {len(rows)}\n255\n".encode() + data)
    return name


def png(tmp_path: Path, array: np.ndarray, mode: str, name: str = "m.png") -> str:
    """Write a PNG with Pillow (an encoder that is not ours); return its name."""
    Image.fromarray(array, mode=mode).save(tmp_path / name)  # type: ignore[call-arg]
    return name


def yaml_for(image: str, mode: str = "trinary", negate: int = 0, extra: str = "") -> str:
    return (
        f"image: {image}\nmode: {mode}\nresolution: 0.5\norigin: [0, 0, 0]\nnegate: {negate}\n"
        f"occupied_thresh: 0.65\nfree_thresh: 0.196\n{extra}"
    )


def cells(grid: OccupancyGrid) -> list[float]:
    """Return a one-row map's cells left to right, NaN for unknown."""
    return [
        math.nan if u else float(o)
        for o, u in zip(grid.occupancy[:, 0], grid.unknown[:, 0], strict=True)
    ]


@pytest.mark.parametrize(("mode", "negate"), sorted(EXPECTED))
def test_modes_and_negate_follow_map_server(tmp_path: Path, mode: str, negate: int) -> None:
    name = pgm(tmp_path, [ROW])
    read = load_ros_map(write_yaml(tmp_path, yaml_for(name, mode, negate)))
    np.testing.assert_allclose(cells(read[0]), EXPECTED[(mode, negate)], rtol=0, atol=1e-12)
    if mode == "raw" and negate:
        assert any("negate is ignored in raw mode" in w for w in read[1])


def test_hand_made_pgm_orientation(tmp_path: Path) -> None:
    # 3 columns (x) by 2 rows; row 0 is the TOP (max y). Black = occupied, white = free.
    (tmp_path / "m.pgm").write_bytes(
        b"P5\n# comment\n3 2\n255\n" + bytes([0, 255, 205, 255, 255, 0])
    )
    path = write_yaml(
        tmp_path,
        "image: m.pgm\nresolution: 0.5\norigin: [1.0, -2.0, 0.0]\nnegate: 0\n"
        "occupied_thresh: 0.65\nfree_thresh: 0.196  # comment\n",
    )
    grid = read_map(path)
    assert grid.shape == (3, 2)
    assert (grid.resolution_m, grid.origin_x_m, grid.origin_y_m) == (0.5, 1.0, -2.0)
    assert grid.occupancy[0, 1] == 1.0 and not grid.unknown[0, 1]  # top-left: ix 0, iy 1
    assert grid.unknown[2, 1]
    assert grid.occupancy[2, 0] == 1.0 and not grid.unknown[2, 0]
    assert grid.occupancy[0, 0] == 0.0 and grid.occupancy[1, 0] == 0.0
    assert grid.occupancy[1, 1] == 0.0


def test_ascii_pgm_matches_binary(tmp_path: Path) -> None:
    (tmp_path / "a.pgm").write_text("P2\n# gray\n7 1\n255\n" + " ".join(map(str, ROW)) + "\n")
    grid = read_ros_map(write_yaml(tmp_path, yaml_for("a.pgm")))
    np.testing.assert_allclose(cells(grid), EXPECTED[("trinary", 0)])


def test_sixteen_bit_pgm_and_maxval(tmp_path: Path) -> None:
    # maxval 1000: occ = (1000 - v) / 1000, so 700 -> 0.3 (unknown), 100 -> 0.9 (occupied)
    samples = b"".join(v.to_bytes(2, "big") for v in (100, 700, 1000))
    (tmp_path / "a.pgm").write_bytes(b"P5\n3 1\n1000\n" + samples)
    grid = read_ros_map(write_yaml(tmp_path, yaml_for("a.pgm")))
    np.testing.assert_allclose(cells(grid), [1.0, U, 0.0])


SAVER_ROW = [[205, 205, 205, 254]]  # three map_saver unknowns, one free cell


@pytest.mark.parametrize(
    ("mode", "thresholds", "expected", "warning"),
    [
        ("trinary", "", [U, U, U, 0.0], None),
        (
            "trinary",
            "free_thresh: 0.25\n",
            [50 / 255, 50 / 255, 50 / 255, 0.0],  # 205 free by the rule, keeping P 0.196
            "free_thresh 0.25 reads pixel 205 (map_saver's unknown) as free: 75% of the map's "
            "cells; set free_thresh to 0.196 or less to keep them unknown",
        ),
        (
            "trinary",
            "occupied_thresh: 0.1\n",
            [1.0, 1.0, 1.0, 0.0],
            "occupied_thresh 0.1 reads pixel 205 (map_saver's unknown) as occupied: 75% of the "
            "map's cells; set occupied_thresh to 0.197 or more to keep them unknown",
        ),
        (
            "scale",
            "",
            [(50 / 255 - 0.196) / 0.454] * 3 + [0.0],
            "scale mode reads opaque pixel 205 (map_saver's unknown) as known, occupancy "
            "0.00017: 75% of the map's cells; use mode: trinary, or make those pixels "
            "transparent in a PNG, to keep them unknown",
        ),
        (
            "scale",
            "free_thresh: 0.25\n",
            [0.0, 0.0, 0.0, 0.0],
            "scale mode with free_thresh 0.25 reads opaque pixel 205 (map_saver's unknown) as "
            "free: 75% of the map's cells; use mode: trinary",
        ),
        ("raw", "", [U, U, U, U], None),
    ],
)
def test_saver_unknown_in_each_mode(
    tmp_path: Path, mode: str, thresholds: str, expected: list[float], warning: str | None
) -> None:
    name = pgm(tmp_path, SAVER_ROW)
    body = f"image: {name}\nmode: {mode}\nresolution: 0.5\norigin: [0, 0, 0]\n{thresholds}"
    if mode == "raw":  # raw needs a free cell: pixel 0 is 0 %
        name = pgm(tmp_path, [[205, 205, 205, 0]])
        expected = [U, U, U, 0.0]
    try:
        read = load_map(write_yaml(tmp_path, body))
    except InputError as exc:
        pytest.fail(str(exc))
    np.testing.assert_allclose(cells(read.grid), expected, atol=1e-12)
    if warning is None:
        assert read.warnings == ()
    else:
        assert len(read.warnings) == 1 and read.warnings[0].startswith(warning)


def test_share_counts_every_cell(tmp_path: Path) -> None:
    rows = [[205] * 10 for _ in range(3)] + [[254] * 10]  # 30 of 40 cells
    rows[0][0] = 0
    body = yaml_for(pgm(tmp_path, rows), extra="").replace("0.196", "0.25")
    (warning,) = load_map(write_yaml(tmp_path, body)).warnings
    assert "as free: 72% of the map's cells" in warning  # 29 / 40 = 72.5 %


def test_alpha_in_trinary_mode_is_averaged_in(tmp_path: Path) -> None:
    # gray 205 opaque: occ = (1020 - (3 * 205 + 255)) / 1020 = 0.147 -> free at 0.196;
    # gray 205 transparent: occ = (1020 - 615) / 1020 = 0.397 -> unknown
    la = np.array([[[205, 255], [205, 0], [255, 255], [0, 255]]], dtype=np.uint8)
    read = load_map(write_yaml(tmp_path, yaml_for(png(tmp_path, la, "LA"))))
    np.testing.assert_allclose(cells(read.grid), [0.0, U, 0.0, 1.0])
    (warning,) = read.warnings
    assert warning.startswith(
        "free_thresh 0.196 reads pixel 205 (map_saver's unknown) with its alpha averaged in, "
        "as trinary mode does, as free: 25% of the map's cells; set free_thresh to 0.147 or less"
    )


def test_alpha_in_scale_mode_marks_unknown(tmp_path: Path) -> None:
    # scale: any pixel that is not opaque is unknown; opaque 205 is a known cell, no warning
    rgba = np.array(
        [[[205, 205, 205, 255], [205, 205, 205, 0], [0, 0, 0, 128], [255, 255, 255, 255]]],
        dtype=np.uint8,
    )
    read = load_map(write_yaml(tmp_path, yaml_for(png(tmp_path, rgba, "RGBA"), "scale")))
    np.testing.assert_allclose(cells(read.grid), [(OCC[4] - 0.196) / 0.454, U, U, 0.0])
    assert read.warnings == ()


def test_rgb_is_averaged(tmp_path: Path) -> None:
    # (255, 0, 0): level 85, occ 0.667 -> occupied; (0, 255, 255): occ 0.333 -> unknown
    rgb = np.array([[[255, 0, 0], [0, 255, 255], [255, 255, 255]]], dtype=np.uint8)
    grid = read_ros_map(write_yaml(tmp_path, yaml_for(png(tmp_path, rgb, "RGB"))))
    np.testing.assert_allclose(cells(grid), [1.0, U, 0.0])
    grid = read_ros_map(write_yaml(tmp_path, yaml_for("m.png", "scale"), "s.yaml"))
    np.testing.assert_allclose(cells(grid), [1.0, (1 / 3 - 0.196) / 0.454, 0.0])


def test_gray_palette_one_bit_and_sixteen_bit_png(tmp_path: Path) -> None:
    gray = np.array([ROW], dtype=np.uint8)
    palette = Image.fromarray(np.arange(len(ROW), dtype=np.uint8)[None, ::-1].copy(), mode="P")
    palette.putpalette([v for g in ROW[::-1] for v in (g, g, g)])  # read by colour, not index
    for name, img in [
        ("l.png", Image.fromarray(gray)),
        ("p.png", palette),
        ("i16.png", Image.fromarray(gray.astype(np.uint16) * 257)),
    ]:
        img.save(tmp_path / name)
        grid = read_ros_map(write_yaml(tmp_path, yaml_for(name), name + ".yaml"))
        np.testing.assert_allclose(cells(grid), EXPECTED[("trinary", 0)], err_msg=name)
    Image.fromarray(np.array([[0, 255]], dtype=np.uint8)).convert("1").save(tmp_path / "b.png")
    grid = read_ros_map(write_yaml(tmp_path, yaml_for("b.png"), "b.yaml"))
    np.testing.assert_allclose(cells(grid), [1.0, 0.0])


def _png_bytes(tmp_path: Path) -> bytes:
    buf = io.BytesIO()
    Image.fromarray(np.full((8, 8), 254, dtype=np.uint8)).save(buf, format="PNG")
    return buf.getvalue()


@pytest.mark.parametrize(
    ("damage", "problem"),
    [
        (lambda b: b[:-20], "truncated PNG"),
        (lambda b: b[:20] + bytes([b[20] ^ 0xFF]) + b[21:], "chunk IHDR at byte 8 fails its CRC"),
        (lambda b: b"\x89PNG\n\r" + b[6:], "bad signature"),
        (lambda b: b[:8], "truncated PNG"),
        (lambda b: b"GIF89a" + bytes(30), "cannot decode map image"),
        (lambda b: b"", "cannot decode map image"),
    ],
)
def test_damaged_png(tmp_path: Path, damage: object, problem: str) -> None:
    assert callable(damage)
    (tmp_path / "m.png").write_bytes(damage(_png_bytes(tmp_path)))
    with pytest.raises(InputError, match=problem) as info:
        read_ros_map(write_yaml(tmp_path, yaml_for("m.png")))
    assert "\n" not in str(info.value) and "m.png" in str(info.value)


@pytest.mark.parametrize(
    ("data", "problem"),
    [
        (b"P5\n2 2\n255\n\x00", "PGM has 1 pixels, expected 4"),
        (b"P5\n2 2\n", "truncated PGM header"),
        (b"P5\n2 x\n255\n\x00\x00\x00\x00", "bad PGM header"),
        (b"P5\n2 1\n0\n\x00\x00", "maxval 0"),
        (b"P2\n2 1\n255\n0 1x\n", "PGM pixel is not a number"),
        (b"P2\n2 1\n255\n0\n", "PGM has 1 pixels, expected 2"),
        (b"P2\n2 1\n255\n0 300\n", "above its maxval"),
        (b"P2\n2 1\n255\n0 1234567\n", "out of range"),
    ],
)
def test_damaged_pgm(tmp_path: Path, data: bytes, problem: str) -> None:
    (tmp_path / "m.pgm").write_bytes(data)
    with pytest.raises(InputError, match=problem):
        read_ros_map(write_yaml(tmp_path, yaml_for("m.pgm")))


def test_missing_image_names_yaml_and_image(tmp_path: Path) -> None:
    path = write_yaml(tmp_path, yaml_for("gone.pgm"))
    with pytest.raises(InputError) as info:
        read_map(path)
    text = str(info.value)
    assert text.startswith(f"{path}: map image {tmp_path / 'gone.pgm'} not found")
    assert "\n" not in text


def test_rotated_origin(tmp_path: Path) -> None:
    # 3 columns x 2 rows; the pixel at column i, row from the bottom j is cell (i, j) of the
    # map's own frame, whose lower-left corner is at origin + R(yaw) (i, j) * resolution.
    rows = [[0, 255, 255], [255, 255, 0]]  # occupied: (0, 1) top-left and (2, 0) bottom-right
    name = pgm(tmp_path, rows)
    for yaw, shape, origin, occupied in [
        ("0", (3, 2), (0.0, 0.0), {(0, 1), (2, 0)}),
        ("1.5707963267948966", (2, 3), (-1.0, 0.0), {(0, 0), (1, 2)}),  # (i, j) -> (1-j, i)
        ("1.57", (2, 3), (-1.0, 0.0), {(0, 0), (1, 2)}),  # a yaw written with 3 digits
        ("3.141592653589793", (3, 2), (-1.5, -1.0), {(2, 0), (0, 1)}),  # -> (2-i, 1-j)
        ("-1.5707963267948966", (2, 3), (0.0, -1.5), {(1, 2), (0, 0)}),  # -> (j, 2-i)
    ]:
        body = f"image: {name}\nresolution: 0.5\norigin: [0.0, 0.0, {yaw}]\n"
        grid = read_ros_map(write_yaml(tmp_path, body))
        assert grid.shape == shape, yaw
        assert (grid.origin_x_m, grid.origin_y_m) == pytest.approx(origin), yaw
        got = {tuple(int(v) for v in ij) for ij in np.argwhere(grid.occupancy == 1.0)}
        assert got == occupied, yaw
    body = f"image: {name}\nresolution: 0.5\norigin: [0.0, 0.0, 0.5]\n"
    with pytest.raises(InputError, match=r"yaw 0\.5 rad is not a multiple of 90 degrees"):
        read_ros_map(write_yaml(tmp_path, body))


def test_real_world_yamls(tmp_path: Path) -> None:
    sub = tmp_path / "maps"
    sub.mkdir()
    pgm(sub, [[0, 254, 205]], "my map#1.pgm")
    absolute = sub / "my map#1.pgm"
    for body in [
        # Nav2 / slam_toolbox map_saver
        "image: 'my map#1.pgm'\nmode: trinary\nresolution: 0.05\norigin: [-1.0, -2.5, 0]\n"
        "negate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n",
        # ROS 1 map_saver: absolute path, fixed-point numbers, trailing blank line
        f"image: {absolute}\nresolution: 0.050000\norigin: [-1.000000, -2.500000, 0.000000]\n"
        "negate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n\n",
        # hand-written: BOM, document marker, comments, quotes, block list, bool, CRLF, extras
        '\ufeff---\n# a map\n"image": "my map#1.pgm"  # quoted\r\nresolution: 5e-2\r\n'
        "origin:\n  - -1.0\n  - -2.5\n  - 0.0\nnegate: false\nmode: 'trinary'\n"
        "elevation:\n  min_height: 3\n  image: other.pgm\n",
    ]:
        (sub / "m.yaml").write_bytes(body.encode())
        grid = read_ros_map(sub / "m.yaml")
        assert (grid.resolution_m, grid.origin_x_m, grid.origin_y_m) == (0.05, -1.0, -2.5)
        np.testing.assert_array_equal(grid.unknown[:, 0], [False, False, True])
        np.testing.assert_array_equal(grid.occupancy[:2, 0], [1.0, 0.0])


@pytest.mark.parametrize(
    ("body", "problem"),
    [
        ("image: m.pgm\norigin: [0, 0, 0]\n", "lacks resolution"),
        ("image: m.pgm\nresolution: x\norigin: [0, 0, 0]\n", "resolution is not a number"),
        ("image: m.pgm\nresolution: 1\norigin: [0, 0]\n", "origin must be [x, y, yaw]"),
        ("image: m.pgm\nresolution: 1\norigin: 0\n", "origin must be [x, y, yaw]"),
        ("image: m.pgm\nresolution: 1\norigin: [0, 0, 0]\nmode: foo\n", "mode 'foo' is not"),
        ("image: m.pgm\nresolution: 1\norigin: [0, 0, 0]\nnegate: maybe\n", "negate must be"),
        ("image: m.pgm\nresolution 1\n", "expected 'key: value'"),
        ("image: 'm.pgm\nresolution: 1\norigin: [0, 0, 0]\n", "unterminated quoted value"),
        ("- 1\nimage: m.pgm\n", "list item outside a list"),
        ("resolution: 1\norigin: [0, 0, 0]\n", "lacks image"),
        ("image: ''\nresolution: 1\norigin: [0, 0, 0]\n", "image is empty"),
        (
            "image: m.pgm\nresolution: 1\norigin: [0, 0, 0]\nmode: scale\nfree_thresh: 0.7\n",
            "scale mode needs free_thresh",
        ),
    ],
)
def test_bad_yaml(tmp_path: Path, body: str, problem: str) -> None:
    pgm(tmp_path, [[0, 255]])
    with pytest.raises(InputError, match=problem.replace("[", r"\[").replace("]", r"\]")):
        read_ros_map(write_yaml(tmp_path, body))


@pytest.mark.parametrize(
    ("body", "problem"),
    [
        ("resolution: inf\norigin: [0, 0, 0]\n", "resolution inf m is outside"),
        ("resolution: .nan\norigin: [0, 0, 0]\n", "resolution nan m is outside"),
        ("resolution: 1e-300\norigin: [0, 0, 0]\n", "resolution 1e-300 m is outside"),
        ("resolution: 1\norigin: [nan, 0, 0]\n", "is not finite"),
        ("resolution: 1\norigin: [1e300, 0, 0]\n", "is not finite or beyond"),
        ("resolution: 1\norigin: [0, 0, 0]\noccupied_thresh: 2.0\n", "occupied_thresh 2 is"),
        ("resolution: 1\norigin: [0, 0, 0]\nfree_thresh: nan\n", "free_thresh nan is outside"),
    ],
)
def test_values_out_of_range(tmp_path: Path, body: str, problem: str) -> None:
    pgm(tmp_path, [[254, 0]])
    with pytest.raises(InputError, match=problem):
        read_ros_map(write_yaml(tmp_path, "image: m.pgm\n" + body))


@pytest.mark.parametrize(
    ("data", "problem"),
    [
        (b"P5\n2 1\n255\n\x00\x00", "no free cell"),
        (b"P5\n2 1\n255\n\xcd\xcd", "no free cell"),  # all unknown (205)
    ],
)
def test_unusable_images(tmp_path: Path, data: bytes, problem: str) -> None:
    (tmp_path / "m.pgm").write_bytes(data)
    with pytest.raises(InputError, match=problem):
        read_ros_map(write_yaml(tmp_path, "image: m.pgm\nresolution: 1\norigin: [0, 0, 0]\n"))


def test_image_that_is_a_directory(tmp_path: Path) -> None:
    (tmp_path / "m.pgm").mkdir()
    with pytest.raises(InputError, match="is a directory"):
        read_ros_map(write_yaml(tmp_path, "image: m.pgm\nresolution: 1\norigin: [0, 0, 0]\n"))


def _random_grid(unknown_share: float = 0.2) -> OccupancyGrid:
    rng = np.random.default_rng(1)
    occupancy = rng.random((7, 5))
    unknown = rng.random((7, 5)) < unknown_share
    occupancy[unknown] = 1.0
    occupancy[0, 0], unknown[0, 0] = 0.0, False
    return OccupancyGrid(occupancy, unknown, 0.05, origin_x_m=-1.5, origin_y_m=2.25)


def test_scale_round_trip_png(tmp_path: Path) -> None:
    grid = _random_grid()
    path = write_ros_map(grid, tmp_path / "out" / "g.yaml", image="png")
    back = load_map(path)
    assert back.warnings == ()
    np.testing.assert_array_equal(back.grid.unknown, grid.unknown)
    np.testing.assert_allclose(back.grid.occupancy, grid.occupancy, atol=0.5 / 255 + 1e-12)
    geometry = (back.grid.resolution_m, back.grid.origin_x_m, back.grid.origin_y_m)
    assert geometry == (0.05, -1.5, 2.25)
    assert sorted(p.name for p in path.parent.iterdir()) == ["g.png", "g.yaml"]
    assert Image.open(path.parent / "g.png").mode == "RGBA"  # as Nav2's map_saver writes


def test_scale_pgm_needs_no_unknown(tmp_path: Path) -> None:
    known = _random_grid(unknown_share=0.0)
    back = read_ros_map(write_ros_map(known, tmp_path / "k.yaml"))
    np.testing.assert_allclose(back.occupancy, known.occupancy, atol=0.5 / 255 + 1e-12)
    assert not back.unknown.any()
    with pytest.raises(ValueError, match="image='png'"):
        write_ros_map(_random_grid(), tmp_path / "u.yaml")


def test_trinary_round_trip_like_map_saver(tmp_path: Path) -> None:
    occupancy = np.array([[0.0, 0.19, 0.2, 0.5, 0.64, 0.65, 1.0, 1.0]])
    unknown = np.zeros_like(occupancy, dtype=bool)
    unknown[0, -1] = True
    grid = OccupancyGrid(occupancy.T.copy(), unknown.T.copy(), 0.1)
    for image in ("pgm", "png"):
        path = write_ros_map(grid, tmp_path / f"t_{image}.yaml", mode="trinary", image=image)
        pixels = np.asarray(Image.open(path.with_suffix("." + image)))[0]
        # map_saver: percent <= 20 (rint(19.6)) -> 254, >= 65 -> 0, else or unknown -> 205
        np.testing.assert_array_equal(pixels, [254, 254, 254, 205, 205, 0, 0, 205])
        read = load_map(path)
        assert read.warnings == ()
        np.testing.assert_allclose(cells(read.grid), [0, 0, 0, U, U, 1, 1, U])


def test_trinary_with_free_thresh_above_saver_unknown(tmp_path: Path) -> None:
    grid = _random_grid()
    path = write_ros_map(grid, tmp_path / "f.yaml", mode="trinary", free_thresh=0.25)
    assert "free_thresh: 0.25\n" in path.read_text()
    read = load_map(path)
    # the written unknown (205) cells and the in-between ones read back as free, as in ROS
    percent = np.rint(grid.occupancy * 100)
    saver_unknown = grid.unknown | ((percent > 25) & (percent < 65))
    assert not read.grid.unknown.any()
    # ... keeping their pixel's P(occupied), 50 / 255, above init_max_occupancy's default
    np.testing.assert_array_equal(read.grid.occupancy[saver_unknown], 50 / 255)
    share = 100 * saver_unknown.mean()
    (warning,) = read.warnings
    expected = f"free_thresh 0.25 reads pixel 205 (map_saver's unknown) as free: {share:.0f}%"
    assert warning.startswith(expected)


def test_raw_round_trip(tmp_path: Path) -> None:
    grid = _random_grid()
    back = read_ros_map(write_ros_map(grid, tmp_path / "r.yaml", mode="raw"))
    np.testing.assert_array_equal(back.unknown, grid.unknown)
    np.testing.assert_allclose(back.occupancy, np.rint(grid.occupancy * 100) / 100)


def test_write_takes_numpy_scalars(tmp_path: Path) -> None:
    grid = _random_grid()
    grid = OccupancyGrid(grid.occupancy, grid.unknown, np.float64(0.05), np.float64(-1.5), 2.25)
    path = write_ros_map(grid, tmp_path / "n.yaml", mode="trinary", free_thresh=np.float64(0.25))
    assert "origin: [-1.5, 2.25, 0.0]\n" in path.read_text()
    assert read_ros_map(path).resolution_m == 0.05


def test_write_refuses_bad_arguments(tmp_path: Path) -> None:
    grid = _random_grid()
    with pytest.raises(ValueError, match="mode"):
        write_ros_map(grid, tmp_path / "a.yaml", mode="ternary")
    with pytest.raises(ValueError, match="image"):
        write_ros_map(grid, tmp_path / "a.yaml", image="jpg")
    with pytest.raises(ValueError, match="round-trip"):
        write_ros_map(grid, tmp_path / "a.yaml", mode="trinary", free_thresh=0.0)
    with pytest.raises(ValueError, match="image's path too"):
        write_ros_map(grid, tmp_path / "a.png", image="png")
    assert list(tmp_path.iterdir()) == []


def test_wean_round_trip(tmp_path: Path) -> None:
    grid = wean_grid()
    back = read_ros_map(write_ros_map(grid, tmp_path / "wean.yaml", image="png"))
    np.testing.assert_array_equal(back.unknown, grid.unknown)
    np.testing.assert_allclose(back.occupancy, grid.occupancy, atol=1 / 255)


def test_light_grey_free_pixels_stay_usable(tmp_path: Path) -> None:
    # pixel 228 (occ 0.106) is free at the default thresholds: a free cell, 0, as map_server's
    read = load_map(write_yaml(tmp_path, yaml_for(pgm(tmp_path, [[228] * 4, [0] * 4]))))
    assert read.warnings == ()
    np.testing.assert_array_equal(read.grid.occupancy, [[1.0, 0.0]] * 4)
