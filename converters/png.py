"""Decode and encode the images of ROS map_server maps: PGM (P2, P5), PNG and other formats.

PGM is decoded here (8 or 16 bit, binary P5 or ASCII P2). PNG files are first walked chunk
by chunk (signature, lengths, CRC-32 of every chunk, IHDR first, IEND last, as libpng checks
them) so that a damaged file is refused with the chunk and byte at fault; the pixels are then
decoded by Pillow, which also reads the other formats map_server accepts (BMP, PPM, ...).
A palette image is read by its colours (as Nav2's GraphicsMagick loader does). Every image
comes back as a ``MapImage``: colour channels (1 gray or 3 RGB), an optional alpha channel
and the maximum sample value. Maps are written as PGM (P5) or PNG (gray or RGBA, 8 bit).
"""

from __future__ import annotations

import io
import re
import struct
import zlib
from pathlib import Path
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from converters.errors import InputError
from converters.limits import MAX_MAP_CELLS

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
_PGM_TOKEN = re.compile(rb"\s*(?:#[^\n]*\n\s*)*(\S+)")
_P2_BYTE_KIND = np.full(256, 2, dtype=np.uint8)
_P2_BYTE_KIND[list(b" \t\n\r\v\f")] = 0
_P2_BYTE_KIND[0x30:0x3A] = 1


class MapImage(NamedTuple):
    """One decoded map image, rows from the top.

    ``color``: (rows, columns, 1 or 3) unsigned samples (gray, or R, G, B); ``alpha``:
    (rows, columns) samples (``maxval`` = opaque) or None when the image has no alpha;
    ``maxval``: the largest sample value (255 for 8-bit images, 65535 for 16-bit).
    """

    color: NDArray[np.uint16]
    alpha: NDArray[np.uint16] | None
    maxval: int


def read_image(path: Path) -> MapImage:
    """Read a map image (PGM, PNG or another format Pillow decodes) into a MapImage."""
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        raise InputError(path, "no such file") from None
    except IsADirectoryError:
        raise InputError(path, "map image is a directory, not a file") from None
    except OSError as exc:
        raise InputError(path, f"map image: cannot read: {exc.strerror or exc}") from None
    if data[:2] in (b"P2", b"P5"):
        return read_pgm_bytes(path, data)
    if data[:8] == PNG_SIGNATURE or data[:4] == PNG_SIGNATURE[:4]:
        check_png_chunks(path, data)
    return _read_with_pillow(path, data)


def read_pgm_bytes(path: Path, data: bytes) -> MapImage:
    """Decode a binary (P5) or ASCII (P2) PGM of 8 or 16 bits per sample."""
    tokens: list[bytes] = []
    pos = 0
    while len(tokens) < 4:
        m = _PGM_TOKEN.match(data, pos)
        if m is None:
            raise InputError(path, "truncated PGM header")
        tokens.append(m.group(1))
        pos = m.end()
    magic = tokens[0]
    if magic not in (b"P5", b"P2"):
        raise InputError(path, f"not a PGM (magic {magic[:4]!r}; need P5 or P2)")
    try:
        width, height, maxval = (int(t) for t in tokens[1:4])
    except ValueError:
        raise InputError(path, "bad PGM header (width, height, maxval must be integers)") from None
    if width <= 0 or height <= 0 or not 0 < maxval < 65536:
        raise InputError(path, f"bad PGM header: {width}x{height} pixels, maxval {maxval}")
    n = width * height
    if n > MAX_MAP_CELLS:
        raise InputError(path, f"PGM of {width}x{height} pixels is too large")
    if magic == b"P5":
        dtype = np.dtype(np.uint8) if maxval < 256 else np.dtype(">u2")
        body = data[pos + 1 : pos + 1 + n * dtype.itemsize]
        if len(body) < n * dtype.itemsize:
            raise InputError(path, f"PGM has {len(body) // dtype.itemsize} pixels, expected {n}")
        pixels = np.frombuffer(body, dtype=dtype).astype(np.uint16)
    else:
        pixels = _ascii_samples(path, data[pos:], n)
    if int(pixels.max(initial=0)) > maxval:
        raise InputError(path, f"PGM has a pixel above its maxval {maxval}")
    return MapImage(pixels.reshape(height, width, 1), None, maxval)


def _ascii_samples(path: Path, body: bytes, n: int) -> NDArray[np.uint16]:
    """Parse the whitespace-separated decimal samples of a P2 body; exactly ``n`` of them."""
    buf = np.frombuffer(body, dtype=np.uint8)
    kind = _P2_BYTE_KIND[buf]  # 0 whitespace, 1 digit, 2 anything else
    if (kind == 2).any():
        raise InputError(path, "PGM pixel is not a number")
    edges = np.diff(kind.view(np.int8), prepend=np.int8(0), append=np.int8(0))
    starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    if starts.size != n:
        raise InputError(path, f"PGM has {starts.size} pixels, expected {n}")
    if n and int((ends - starts).max()) > 5:
        raise InputError(path, "PGM pixel is out of range (more than 5 digits)")
    # only digits and whitespace, at most 5 digits each: numpy's text parser reads them exactly
    values = np.fromstring(body, dtype=np.int64, sep=" ") if n else np.zeros(0, np.int64)
    if values.size != n:
        raise InputError(path, f"PGM has {values.size} pixels, expected {n}")
    if n and int(values.max()) > 65535:
        raise InputError(path, "PGM pixel is out of range (above 65535)")
    return values.astype(np.uint16)


def check_png_chunks(path: Path, data: bytes) -> None:
    """Raise InputError unless ``data`` is a whole PNG: signature, chunk lengths and CRCs."""
    if data[:8] != PNG_SIGNATURE:
        raise InputError(path, "damaged PNG: bad signature (file mangled in transfer?)")
    pos, first, seen_idat = 8, True, False
    while True:
        if pos + 8 > len(data):
            raise InputError(path, f"truncated PNG: ends at byte {len(data)} before IEND")
        length, kind = struct.unpack(">I4s", data[pos : pos + 8])
        name = kind.decode("latin-1")
        if length > 2**31 - 1 or not kind.isalpha():
            raise InputError(path, f"damaged PNG: bad chunk header at byte {pos}")
        end = pos + 12 + length
        if end > len(data):
            raise InputError(path, f"truncated PNG: chunk {name} at byte {pos} is cut short")
        (crc,) = struct.unpack(">I", data[end - 4 : end])
        if zlib.crc32(data[pos + 4 : end - 4]) != crc:
            raise InputError(path, f"damaged PNG: chunk {name} at byte {pos} fails its CRC check")
        if first and kind != b"IHDR":
            raise InputError(path, f"damaged PNG: first chunk is {name}, not IHDR")
        first = False
        seen_idat |= kind == b"IDAT"
        pos = end
        if kind == b"IEND":
            break
    if not seen_idat:
        raise InputError(path, "damaged PNG: no image data (IDAT chunk)")


def _read_with_pillow(path: Path, data: bytes) -> MapImage:
    """Decode an image with Pillow into a MapImage (palette images by their colours)."""
    from PIL import Image

    try:
        with Image.open(io.BytesIO(data)) as img:
            width, height = img.size
            if width * height > MAX_MAP_CELLS:
                raise InputError(path, f"image of {width}x{height} pixels is too large")
            img.load()
            return _to_map_image(path, img)
    except InputError:
        raise
    except Exception as exc:  # Pillow raises many types for damaged files
        text = " ".join(str(exc).split()) or type(exc).__name__
        if "cannot identify image file" in text:
            text = "not an image format map_server reads (PGM, PNG, BMP, ...)"
        raise InputError(path, f"cannot decode map image: {text[:160]}") from None


def _to_map_image(path: Path, img: object) -> MapImage:
    """Convert an opened Pillow image to colour / alpha sample arrays."""
    from PIL import Image

    assert isinstance(img, Image.Image)
    mode = img.mode
    transparent = "transparency" in img.info
    if mode in ("I;16", "I;16B", "I;16L", "I"):
        gray = np.asarray(img).astype(np.int64)
        if gray.size and (gray.min() < 0 or gray.max() > 65535):
            raise InputError(path, f"image samples of mode {mode} are not 16-bit")
        alpha = None
        if transparent and isinstance(img.info["transparency"], int):
            alpha = np.where(gray == img.info["transparency"], 0, 65535).astype(np.uint16)
        return MapImage(gray.astype(np.uint16)[..., None], alpha, 65535)
    if mode == "1":
        img = img.convert("L")
        mode = "L"
    if mode in ("L", "LA") and not (mode == "L" and transparent):
        arr = np.asarray(img).astype(np.uint16)
        if mode == "L":
            return MapImage(arr[..., None], None, 255)
        return MapImage(arr[..., :1], arr[..., 1], 255)
    if mode == "L":
        arr = np.asarray(img.convert("LA")).astype(np.uint16)
        return MapImage(arr[..., :1], arr[..., 1], 255)
    if mode in ("P", "PA", "RGB", "RGBA"):
        has_alpha = mode in ("PA", "RGBA") or transparent
        arr = np.asarray(img.convert("RGBA" if has_alpha else "RGB")).astype(np.uint16)
        return MapImage(arr[..., :3], arr[..., 3] if has_alpha else None, 255)
    raise InputError(
        path, f"image mode {mode} is not supported (need gray, gray+alpha, RGB, RGBA or palette)"
    )


def encode_pgm(pixels: NDArray[np.uint8]) -> bytes:
    """Return a binary (P5) PGM of a (rows, columns) uint8 image."""
    height, width = pixels.shape
    return f"P5\n{width} {height}\n255\n".encode() + np.ascontiguousarray(pixels).tobytes()


def encode_png(pixels: NDArray[np.uint8]) -> bytes:
    """Return an 8-bit PNG of a (rows, columns) gray or (rows, columns, 4) RGBA uint8 image."""
    height, width = pixels.shape[:2]
    channels = 1 if pixels.ndim == 2 else int(pixels.shape[2])
    if channels not in (1, 4):
        raise ValueError(f"need a gray or RGBA image, got {channels} channels")
    rows = np.zeros((height, 1 + width * channels), dtype=np.uint8)  # filter byte 0: None
    rows[:, 1:] = pixels.reshape(height, width * channels)
    header = struct.pack(">IIBBBBB", width, height, 8, 0 if channels == 1 else 6, 0, 0, 0)
    return (
        PNG_SIGNATURE
        + _chunk(b"IHDR", header)
        + _chunk(b"IDAT", zlib.compress(rows.tobytes(), 6))
        + _chunk(b"IEND", b"")
    )


def _chunk(kind: bytes, body: bytes) -> bytes:
    """Return one PNG chunk: length, type, data, CRC-32 of type and data."""
    return struct.pack(">I", len(body)) + kind + body + struct.pack(">I", zlib.crc32(kind + body))
