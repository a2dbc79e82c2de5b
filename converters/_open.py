"""Open input files transparently whether or not they are gzip-compressed."""

from __future__ import annotations

import gzip
import zlib
from collections.abc import Iterator
from pathlib import Path
from typing import IO, cast

from converters.errors import InputError

GZIP_MAGIC = b"\x1f\x8b"


_DAMAGED = (OSError, EOFError, zlib.error)


def _damaged(path: Path, exc: BaseException) -> InputError:
    """Return the error for a file that cannot be read or decompressed."""
    if isinstance(exc, IsADirectoryError):
        return InputError(path, "is a directory, not a file")
    if isinstance(exc, FileNotFoundError):
        return InputError(path, "no such file")
    if isinstance(exc, PermissionError):
        return InputError(path, "permission denied")
    text = " ".join(str(exc).split()) or type(exc).__name__
    return InputError(path, f"cannot read (damaged or truncated gzip?): {text[:120]}")


def is_gzip(path: Path) -> bool:
    """Return whether ``path`` is gzip-compressed (by its magic bytes or a ``.gz`` suffix)."""
    try:
        with open(path, "rb") as f:
            head = f.read(2)
    except OSError as exc:
        raise _damaged(path, exc) from None
    return head == GZIP_MAGIC or (len(head) < 2 and path.suffix == ".gz")


def open_binary(path: Path) -> IO[bytes]:
    """Open ``path`` for reading bytes, decompressing gzip on the fly."""
    if is_gzip(path):
        return cast(IO[bytes], gzip.open(path, "rb"))
    return open(path, "rb")


def read_bytes(path: Path) -> bytes:
    """Return the whole (decompressed) content of ``path``; raise InputError if damaged."""
    try:
        with open_binary(path) as f:
            return f.read()
    except _DAMAGED as exc:
        raise _damaged(path, exc) from None


def iter_lines(path: Path) -> Iterator[bytes]:
    """Yield the (decompressed) lines of ``path``; raise InputError if it is damaged."""
    try:
        with open_binary(path) as f:
            yield from f
    except _DAMAGED as exc:
        raise _damaged(path, exc) from None
