"""Open input files transparently whether or not they are gzip-compressed."""

from __future__ import annotations

import gzip
from pathlib import Path
from typing import IO, cast

GZIP_MAGIC = b"\x1f\x8b"


def is_gzip(path: Path) -> bool:
    """Return whether ``path`` is gzip-compressed (by its magic bytes or a ``.gz`` suffix)."""
    with open(path, "rb") as f:
        head = f.read(2)
    return head == GZIP_MAGIC or (len(head) < 2 and path.suffix == ".gz")


def open_binary(path: Path) -> IO[bytes]:
    """Open ``path`` for reading bytes, decompressing gzip on the fly."""
    if is_gzip(path):
        return cast(IO[bytes], gzip.open(path, "rb"))
    return open(path, "rb")


def read_bytes(path: Path) -> bytes:
    """Return the whole (decompressed) content of ``path``."""
    with open_binary(path) as f:
        return f.read()
