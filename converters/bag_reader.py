"""Read a ROS bag (rosbag2 folder, lone .db3 or .mcap, ROS 1 .bag) into the filter's input.

The container is read with ``rosbags``' rosbag2 and rosbag1 readers (what its AnyReader wraps,
without parsing the definitions of topics that are not read); little-endian CDR of the four
standard types goes through direct decoders, anything else is deserialized with a typestore
of the bag's own definitions, or a ROS 2 Humble / ROS 1 Noetic typestore for bags that carry
none (a Humble ``.db3``). Topics are found by message type: the one sensor_msgs/LaserScan topic, the
one nav_msgs/Odometry topic (or, without one, odometry from ``/tf``), ``/tf`` and
``/tf_static``, and the map topic's nav_msgs/OccupancyGrid. See ``converters.bag_assembly``
for how scans, odometry and the TF tree become a ``ScanSequence``. Every damaged or
unusable input raises InputError naming the file and the problem.
"""

from __future__ import annotations

import functools
import os
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

from converters.bag_assembly import BagOptions, Collected, McapLog, assemble
from converters.bag_records import KIND_OF_TYPE, OdomMsg, decode_cdr, from_object
from converters.errors import InputError

__all__ = ["BagOptions", "McapLog", "bag_kind", "read_bag", "read_kind"]

_MAGIC = {
    b"\x89MCAP": "mcap",
    b"SQLite format 3\x00": "db3",
    b"#ROSBAG V2.0\n": "rosbag1",
}
_SUFFIX = {"mcap": ".mcap", "db3": ".db3", "rosbag1": ".bag"}
_WHAT = {
    "rosbag2": "rosbag2 folder",
    "mcap": "MCAP file",
    "db3": "rosbag2 SQLite file",
    "rosbag1": "ROS 1 bag",
}
EXPECTED = (
    "expected a ROS bag: a rosbag2 folder (with metadata.yaml), a .db3, an .mcap or a ROS 1 .bag"
)
TF_TOPICS = ("/tf", "/tf_static")
DEFAULT_OPTIONS = BagOptions()
"""Every topic and frame found on its own; no map required."""


def bag_kind(path: str | os.PathLike[str]) -> str | None:
    """Return "rosbag2", "db3", "mcap" or "rosbag1" for a bag at ``path``, else None.

    A folder is a rosbag2 bag when it holds ``metadata.yaml`` (the file itself names its
    folder); a file is judged by its first bytes, whatever its name.
    """
    p = Path(path)
    if p.is_dir():
        return "rosbag2" if (p / "metadata.yaml").is_file() else None
    if p.name == "metadata.yaml" and p.is_file():
        return "rosbag2"
    try:
        with open(p, "rb") as f:
            head = f.read(16)
    except OSError:
        return None
    return next((kind for magic, kind in _MAGIC.items() if head.startswith(magic)), None)


def _one_line(exc: BaseException) -> str:
    """Return an exception's message on one line, at most 200 characters."""
    text = " ".join(str(exc).split()) or type(exc).__name__
    return text[:200]


def _not_a_bag(path: Path) -> InputError:
    """Return the error for a path that is no supported bag."""
    if path.is_dir():
        return InputError(path, f"is a folder without metadata.yaml; {EXPECTED}")
    what = {".db3": "db3", ".mcap": "mcap", ".bag": "rosbag1"}.get(path.suffix.lower())
    if what is not None:
        return InputError(path, f"is not a valid {_WHAT[what]} (damaged, truncated or misnamed?)")
    return InputError(path, f"is not a ROS bag; {EXPECTED}")


def _storage_path(path: Path, kind: str, tmp: Callable[[], str]) -> Path:
    """Return the path rosbags opens: the folder, or the file under the suffix it expects."""
    if kind == "rosbag2":
        return path if path.is_dir() else path.parent
    if path.suffix == _SUFFIX[kind]:
        return path
    link = Path(tmp()) / f"bag{_SUFFIX[kind]}"
    link.symlink_to(path.resolve())
    return link


def _check_sqlite(name: str, path: Path) -> None:
    """Raise InputError if an SQLite file is shorter than the pages its header declares."""
    with open(path, "rb") as f:
        head = f.read(100)
        size = f.seek(0, os.SEEK_END)
    if len(head) < 100:
        raise InputError(name, f"not a readable rosbag2 SQLite file: {path.name} is truncated")
    page = int.from_bytes(head[16:18], "big")
    page = 65536 if page == 1 else page
    pages = int.from_bytes(head[28:32], "big")
    if head[24:28] == head[92:96] and size < page * pages:
        raise InputError(
            name, f"not a readable rosbag2 SQLite file: {path.name} is truncated ({size} of "
            f"the {page * pages} bytes its header declares)",
        )  # fmt: skip


def _choose(
    name: str, what: str, flag: str, candidates: list[str], requested: str | None, present: str
) -> str | None:
    """Return the topic to read among ``candidates`` (``requested`` or the only one)."""
    if requested is not None:
        if requested not in candidates:
            listing = ", ".join(candidates) or "none"
            raise InputError(
                name, f"no {what} topic {requested} ({what} topics: {listing}; "
                f"topics present: {present})",
            )  # fmt: skip
        return requested
    if len(candidates) > 1:
        raise InputError(
            name, f"several {what} topics ({', '.join(candidates)}); choose one with {flag}"
        )
    return candidates[0] if candidates else None


@functools.cache
def _fallback_typestore(is2: bool) -> Any:
    """Return the typestore for bags without message definitions (ROS 2 Humble, ROS 1 Noetic)."""
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    if is2:
        return get_typestore(Stores.ROS2_HUMBLE)
    store = get_typestore(Stores.ROS1_NOETIC)
    tf = "geometry_msgs/TransformStamped[] transforms"
    store.register(get_types_from_msg(tf, "tf2_msgs/msg/TFMessage"))
    return store


def _connection_typestore(conn: Any, is2: bool) -> Any:
    """Return a typestore of the connection's own message definition (else the fallback)."""
    from rosbags.interfaces import MessageDefinitionFormat
    from rosbags.typesys import Stores, get_types_from_idl, get_types_from_msg, get_typestore

    fmt, text = conn.msgdef.format, conn.msgdef.data
    if fmt == MessageDefinitionFormat.NONE or not text:
        return _fallback_typestore(is2)
    if fmt == MessageDefinitionFormat.MSG:
        types = get_types_from_msg(text, conn.msgtype)
    else:  # IDL: one definition, or several after separator lines as rosbag2 writes them
        sep = "=" * 80 + "\n"
        types = {}
        parts = text.split(sep)[1:] if text.startswith(f"{sep}IDL: ") else [f"\n{text}"]
        for part in parts:
            types.update(get_types_from_idl(part.split("\n", 1)[1]))
    store = get_typestore(Stores.EMPTY)
    store.register(types)
    return store


def _decoder(conn: Any, is2: bool) -> Callable[[bytes], Any]:
    """Return a function decoding one connection's raw messages to records.

    Little-endian CDR of the standard types takes the direct decoders; a typestore (built
    from the bag's definition on first need) deserializes anything else.
    """
    kind, msgtype = KIND_OF_TYPE[conn.msgtype], conn.msgtype
    made: list[Callable[[bytes, str], Any]] = []

    def deserialize(raw: bytes) -> Any:
        if not made:
            store = _connection_typestore(conn, is2)
            made.append(store.deserialize_cdr if is2 else store.deserialize_ros1)
        return from_object(kind, made[0](raw, msgtype))

    if not is2:
        return deserialize

    def decode(raw: bytes) -> Any:
        fast = decode_cdr(kind, raw)
        return fast if fast is not None else deserialize(raw)

    return decode


def _collect(name: str, bag: Path, kind: str, options: BagOptions) -> Collected:
    """Read the chosen topics once into records (rosbags' rosbag1 / rosbag2 readers)."""
    from rosbags.rosbag1 import Reader as Reader1
    from rosbags.rosbag2 import Reader as Reader2

    got = Collected()
    is2 = kind != "rosbag1"
    with (Reader2 if is2 else Reader1)(bag) as reader:
        types = {topic: info.msgtype or "" for topic, info in reader.topics.items()}
        got.topics = set(types)
        present = ", ".join(sorted(types)) or "none"

        def of_kind(k: str) -> list[str]:
            return sorted(t for t, ty in types.items() if KIND_OF_TYPE.get(ty) == k)

        scan_topic = _choose(
            name, "LaserScan", "--scan-topic", of_kind("scan"), options.scan_topic, present
        )
        if scan_topic is None:
            raise InputError(name, f"no sensor_msgs/LaserScan topic (topics present: {present})")
        got.scan_topic = scan_topic
        frames_given = options.odom_frame is not None or options.base_frame is not None
        if frames_given and options.odom_topic is not None:
            raise InputError(
                "--odom-frame/--base-frame",
                "read odometry from /tf; with --odom-topic the frames are its messages' own: "
                "give one or the other",
            )
        odom_topic = None
        if options.odom_topic is not None or not frames_given:
            odom_topic = _choose(
                name, "Odometry", "--odom-topic", of_kind("odom"), options.odom_topic, present
            )
        got.odom_topic = odom_topic
        roles = {scan_topic: "scan"}
        if odom_topic is not None:
            roles[odom_topic] = "odom"
        roles |= {t: "tf" for t in TF_TOPICS if t in of_kind("tf")}
        if options.map_topic in of_kind("map"):
            roles[options.map_topic] = "map"
        conns = [c for c in reader.connections if c.topic in roles]
        decoders = {id(c): _decoder(c, is2) for c in conns}
        for conn, log_t, raw in reader.messages(connections=conns):
            msg = decoders[id(conn)](raw)
            role = roles[conn.topic]
            if role == "scan":
                got.scans.append((msg, log_t))
            elif role == "odom":
                got.odom.append(msg if msg.t_ns else OdomMsg(log_t, msg.frame, msg.child, msg.pose))
            elif role == "map":
                got.grid = msg
            elif conn.topic == "/tf_static":
                for tf in msg:
                    got.tf.add_static(tf.parent, tf.child, tf.pose, tf.upside_down)
            else:
                for tf in msg:
                    got.tf.add_timed(tf.parent, tf.child, tf.t_ns, tf.pose, tf.upside_down)
    if not got.scans:
        raise InputError(name, f"no messages on topic {scan_topic} (topics present: {present})")
    if odom_topic is not None and not got.odom:
        raise InputError(name, f"no messages on topic {odom_topic} (topics present: {present})")
    return got


def read_bag(path: str | os.PathLike[str], options: BagOptions = DEFAULT_OPTIONS) -> McapLog:
    """Read scans (with their odometry pose and laser offset), odometry and the map of a bag."""
    path = Path(path)
    if not path.exists():
        raise InputError(path, "no such file or folder")
    kind = bag_kind(path)
    if kind is None:
        raise _not_a_bag(path)
    return read_kind(path, kind, options)


def read_kind(path: Path, kind: str, options: BagOptions, name: str | None = None) -> McapLog:
    """Read the bag ``path`` of a known ``kind``; errors name ``name`` (default: the path)."""
    name = name if name is not None else str(path)
    with tempfile.TemporaryDirectory(prefix="mcl-bag-") as tmp:
        bag = _storage_path(path, kind, lambda: tmp)
        try:
            for db3 in (
                [bag] if kind == "db3" else sorted(bag.glob("*.db3")) if bag.is_dir() else []
            ):
                _check_sqlite(name, db3)
            got = _collect(name, bag, kind, options)
        except InputError:
            raise
        except MemoryError:  # a damaged length field asks for more than there is
            raise InputError(
                name, f"not a readable {_WHAT[kind]}: ran out of memory (a damaged size field?)"
            ) from None
        except Exception as exc:  # rosbags, sqlite, decompressors, CDR: a damaged bag
            raise InputError(name, f"not a readable {_WHAT[kind]}: {_one_line(exc)}") from None
    try:
        return assemble(name, got, options)
    except (ValueError, IndexError, OverflowError) as exc:  # hostile values in valid messages
        raise InputError(name, f"unusable messages: {_one_line(exc)}") from None
