"""The inputs of the command-line fuzz (``fuzz_cli.py``) and their mutations.

A 39-scan slice of robotdata1, its MCAP (zstd and uncompressed, so that byte flips reach the
message fields) and a ROS map of Wean at 0.2 m; mutations of tokens, lines, bytes, LaserScan
fields, map YAML fields and PGM images, all drawn from a seeded ``random.Random``.
"""

from __future__ import annotations

import gzip
import io
import random
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from mcl.types import OccupancyGrid

_SLICE_LINES = 120  # 81 odometry + 39 scans of robotdata1


# ---------------------------------------------------------------------------------------------
# Inputs
# ---------------------------------------------------------------------------------------------


class Inputs:
    """The valid inputs that cases mutate: a course-log slice, its MCAPs and a ROS map."""

    def __init__(self, root: Path) -> None:
        from converters.bundled import bundled_log_path, bundled_map_path
        from converters.convert import convert_log
        from converters.maps import read_map
        from converters.ros_map import write_ros_map

        self.root = root
        text = gzip.decompress(bundled_log_path("robotdata1").read_bytes()).decode()
        self.log_lines = text.splitlines()[:_SLICE_LINES]
        self.log_path = root / "slice.log"
        self.log_path.write_text("\n".join(self.log_lines) + "\n")
        self.mcap_path = root / "slice.mcap"
        convert_log(self.log_path, bundled_map_path(), self.mcap_path)
        self.mcap = self.mcap_path.read_bytes()
        self.mcap_raw = _uncompressed(self.mcap_path)
        grid = read_map(bundled_map_path())
        small = _downsample(grid, 2)
        self.map_yaml_path = write_ros_map(small, root / "wean.yaml", mode="trinary")
        self.map_yaml = self.map_yaml_path.read_text()
        self.map_pgm = (root / "wean.pgm").read_bytes()

    def write_log(self, d: Path, lines: list[str], name: str = "case.log") -> Path:
        """Write ``lines`` as a course log in ``d``."""
        p = d / name
        p.write_text("\n".join(lines) + "\n")
        return p

    def write_map(self, d: Path, yaml: str | None = None, pgm: bytes | None = None) -> Path:
        """Write the map (optionally changed) as ``d/map.yaml`` + ``d/wean.pgm``."""
        (d / "wean.pgm").write_bytes(self.map_pgm if pgm is None else pgm)
        p = d / "map.yaml"
        p.write_text(self.map_yaml if yaml is None else yaml)
        return p


def _downsample(g: OccupancyGrid, k: int) -> OccupancyGrid:
    """Return ``grid`` with k x k cells merged (max occupancy, any unknown)."""
    import dataclasses

    import numpy as np

    occ, unk = g.occupancy, g.unknown
    nx, ny = (occ.shape[0] // k) * k, (occ.shape[1] // k) * k
    o = occ[:nx, :ny].reshape(nx // k, k, ny // k, k).max(axis=(1, 3))
    u = unk[:nx, :ny].reshape(nx // k, k, ny // k, k).all(axis=(1, 3))
    return dataclasses.replace(
        g,
        occupancy=np.ascontiguousarray(o),
        unknown=np.ascontiguousarray(u),
        resolution_m=g.resolution_m * k,
    )


def _uncompressed(path: Path) -> bytes:
    """Return the MCAP at ``path`` rewritten without chunk compression (byte flips hit fields)."""
    from mcap.reader import make_reader
    from mcap.writer import CompressionType, Writer

    return _rewrite(path, CompressionType.NONE, make_reader, Writer)


def _rewrite(
    path: Path,
    compression: object,
    make_reader: Callable[..., object],
    writer_cls: Callable[..., object],
    scan_data: Callable[[int, bytes], bytes] | None = None,
) -> bytes:
    """Return the MCAP's messages rewritten, ``/scan`` data passed through ``scan_data``."""
    buf = io.BytesIO()
    w: object = writer_cls(buf, compression=compression)
    w.start(profile="ros2", library="fuzz")  # type: ignore[attr-defined]
    schemas: dict[int, int] = {}
    channels: dict[int, int] = {}
    with open(path, "rb") as f:
        reader: object = make_reader(f)
        k = 0
        for schema, channel, message in reader.iter_messages():  # type: ignore[attr-defined]
            if schema.id not in schemas:
                schemas[schema.id] = w.register_schema(schema.name, schema.encoding, schema.data)  # type: ignore[attr-defined]
            if channel.id not in channels:
                channels[channel.id] = w.register_channel(  # type: ignore[attr-defined]
                    channel.topic, channel.message_encoding, schemas[schema.id]
                )
            data = message.data
            if scan_data is not None and channel.topic == "/scan":
                data = scan_data(k, data)
                k += 1
            w.add_message(channels[channel.id], message.log_time, data, message.publish_time)  # type: ignore[attr-defined]
    w.finish()  # type: ignore[attr-defined]
    return buf.getvalue()


def scan_fields_mcap(
    inputs: Inputs, change: Callable[[dict[str, Any]], None], which: int = -1
) -> bytes:
    """Return the slice's MCAP with LaserScan fields changed (scan ``which``; -1: every scan)."""
    import numpy as np
    from mcap.reader import make_reader
    from mcap.writer import CompressionType, Writer

    from converters import cdr

    def scan_data(k: int, data: bytes) -> bytes:
        if which >= 0 and k != which:
            return data
        r = cdr.CdrReader(data)
        t_ns, frame = r.time_ns(), r.string()
        amin, amax, inc, _ti, _st, rmin, rmax = r.unpack(cdr.SCAN_FIELDS, 4)
        ranges = r.array("<f4", 4).copy()
        f: dict[str, Any] = dict(
            t_ns=t_ns, amin=amin, amax=amax, inc=inc, rmin=rmin, rmax=rmax, ranges=ranges
        )
        change(f)
        out = np.asarray(f["ranges"], dtype=np.float32)
        angles = (f["amin"], f["amax"], f["inc"])
        return cdr.encode_laser_scan(int(f["t_ns"]), frame, angles, (f["rmin"], f["rmax"]), out)

    return _rewrite(inputs.mcap_path, CompressionType.ZSTD, make_reader, Writer, scan_data)


# ---------------------------------------------------------------------------------------------
# Mutations
# ---------------------------------------------------------------------------------------------

_EXTREMES = [
    "1e300",
    "-1e300",
    "nan",
    "inf",
    "-inf",
    "-1",
    "0",
    "1e40",
    "1e10",
    "-5",
    "abc",
    "",
    "1e-300",
    "99999999",
    "100000",
    "0x10",
    "1_0",
    "+3",
    "--1",
    "1e",
    "9" * 400,
]


def _random_number(rng: random.Random) -> str:
    if rng.random() < 0.5:
        return rng.choice(_EXTREMES)
    return f"{rng.uniform(-1, 1) * 10 ** rng.randint(-10, 45):.6g}"


def mutate_log(rng: random.Random, lines: list[str]) -> bytes:
    """Return the slice with 1-3 random mutations (tokens, lines or bytes)."""
    ls = list(lines)
    for _ in range(rng.randint(1, 3)):
        op = rng.random()
        i = rng.randrange(len(ls)) if ls else 0
        if op < 0.45 and ls:
            t = ls[i].split()
            if t:
                k = rng.randrange(len(t))
                t[k] = _random_number(rng)
                ls[i] = " ".join(t)
        elif op < 0.55 and ls:
            t = ls[i].split()
            if t:
                del t[rng.randrange(len(t))]
                ls[i] = " ".join(t)
        elif op < 0.62 and ls:
            del ls[i]
        elif op < 0.68 and ls:
            ls.insert(i, ls[i])
        elif op < 0.74 and len(ls) > 1:
            j = min(i + 1, len(ls) - 1)
            ls[i], ls[j] = ls[j], ls[i]
        elif op < 0.80 and ls:
            t = ls[i].split()
            if t:
                t[0] = rng.choice(["O", "L", "X", "l", "", "OO"])
                ls[i] = " ".join(t)
        elif op < 0.85:
            ls.insert(
                i, "".join(rng.choice("OL 0123456789.-e\t") for _ in range(rng.randint(0, 60)))
            )
        else:
            data = bytearray(("\n".join(ls) + "\n").encode())
            if rng.random() < 0.5 and data:
                data = data[: rng.randrange(len(data))]
            else:
                for _ in range(rng.randint(1, 8)):
                    if data:
                        data[rng.randrange(len(data))] = rng.randrange(256)
            return bytes(data)
    return ("\n".join(ls) + "\n").encode()


def mutate_bytes(rng: random.Random, data: bytes) -> bytes:
    """Return ``data`` with random byte flips, a cut, an overwritten or duplicated region."""
    b = bytearray(data)
    op = rng.random()
    if op < 0.45:
        for _ in range(rng.randint(1, 20)):
            b[rng.randrange(len(b))] = rng.randrange(256)
    elif op < 0.65:
        b = b[: rng.randrange(len(b))]
    elif op < 0.85:
        i = rng.randrange(len(b))
        n = rng.randint(1, 256)
        b[i : i + n] = bytes(rng.randrange(256) for _ in range(n))
    else:
        i = rng.randrange(len(b))
        n = rng.randint(1, 4096)
        b[i:i] = b[i : i + n]
    return bytes(b)


def mutate_scan_fields(rng: random.Random, inputs: Inputs) -> bytes:
    """Return the slice's MCAP with one LaserScan field (one scan or all) set to a hostile value."""
    values = [0.0, -1.0, float("nan"), float("inf"), -float("inf"), 1e-9, 1e6, 1e38, 3.0, -3.0]
    key = rng.choice(["amin", "amax", "inc", "rmin", "rmax", "ranges", "t_ns"])
    which = rng.choice([-1, rng.randrange(39)])

    def change(f: dict[str, Any]) -> None:
        import numpy as np

        if key == "ranges":
            r = np.asarray(f["ranges"], dtype=np.float32).copy()
            op = rng.random()
            if op < 0.3:
                r = r[: rng.randrange(len(r) + 1)]
            elif op < 0.5:
                r = np.concatenate([r, r[: rng.randint(1, 50)]])
            else:
                r[rng.randrange(len(r))] = np.float32(rng.choice(values))
            f["ranges"] = r
        elif key == "t_ns":
            f["t_ns"] = rng.choice([0, 1, 2**31 * 10**9 - 1, int(f["t_ns"]) // 2])
        else:
            f[key] = rng.choice(values)

    return scan_fields_mcap(inputs, change, which)


def mutate_map(rng: random.Random, inputs: Inputs, d: Path) -> None:
    """Write a mutated ROS map (YAML field, PGM header, pixels or the image path) into ``d``."""
    yaml, pgm = inputs.map_yaml, inputs.map_pgm
    op = rng.random()
    if op < 0.45:
        lines = yaml.splitlines()
        i = rng.randrange(len(lines))
        key = lines[i].split(":")[0]
        value = rng.choice(
            [
                _random_number(rng),
                "[nan, 0, 0]",
                "[1e300, 0.0, 0.0]",
                "[0, 0]",
                "[0.0, 0.0, 0.5]",
                "[a, b, c]",
                "imgdir",
                "missing.pgm",
                "",
                "2.0",
                "-1",
                "trinary",
                "scale",
                "raw",
                "true",
            ]
        )
        if rng.random() < 0.15:
            del lines[i]
        else:
            lines[i] = f"{key}: {value}"
        yaml = "\n".join(lines) + "\n"
        (d / "imgdir").mkdir(exist_ok=True)
    elif op < 0.65:
        header_end = pgm.index(b"255\n") + 4
        header = pgm[:header_end].decode()
        parts = header.split()
        k = rng.randrange(len(parts))
        parts[k] = rng.choice(
            ["P2", "P6", "P5x", "0", "-1", "99999999", "400", "1", "256", "65535", "x", ""]
        )
        pgm = (" ".join(parts) + "\n").encode() + (pgm[header_end:] if rng.random() < 0.8 else b"")
    elif op < 0.85:
        pgm = mutate_bytes(rng, pgm)
    else:
        header_end = pgm.index(b"255\n") + 4
        fill = rng.choice([0, 255, 205, 254])
        pgm = pgm[:header_end] + bytes([fill]) * (len(pgm) - header_end)
    inputs.write_map(d, yaml, pgm)
