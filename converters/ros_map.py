"""Read and write ROS map_server maps: a YAML file naming an image (PGM, PNG, ...).

The cells follow map_server's rules (Nav2 ``nav2_map_server/src/map_io.cpp``
``loadMapFromFile``; ROS 1 ``map_server/src/image_loader.cpp`` agrees unless noted):

- A pixel's level is the mean of its colour channels (gray, or R, G, B); in ``trinary`` mode
  an alpha channel is averaged in as a fourth channel. ``occ`` = 1 - level / maxval, or
  level / maxval with ``negate``.
- ``trinary`` (the default): occ > occupied_thresh occupied, else occ < free_thresh free, else
  unknown. ``scale``: a pixel that is not opaque is unknown (ROS 1: only alpha 0), else
  occupied / free by the same thresholds, else known with occupancy
  (occ - free_thresh) / (occupied_thresh - free_thresh), kept unquantized (map_server rounds
  it to a percentage). ``raw``: round(level / maxval * 255) is the cell's percentage when in
  0..100, else unknown; ``negate`` is ignored, as Nav2 does (ROS 1 applies it).
- map_saver writes unknown cells as pixel 205 (occ 0.196); settings under which map_server
  reads 205 as free or known (trinary with free_thresh above 0.196, scale mode on an image
  without alpha) are followed and reported in one warning with the share of cells affected.

The image's row 0 is the top of the map; cell [ix, iy] is pixel (row height-1-iy, column ix).
An origin yaw of a multiple of 90 degrees rotates the grid exactly; other yaws are refused
(the cells would not align with the world axes). Only the YAML's flat ``key: value`` lines
(and ``- item`` lists) are parsed; no PyYAML needed. A relative image path is taken from the
YAML's folder, as map_server does.
"""

from __future__ import annotations

import math
import os
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from converters.atomic import atomic_path
from converters.errors import InputError
from converters.limits import (
    MAX_ABS_POSITION_M,
    MAX_RESOLUTION_M,
    MIN_RESOLUTION_M,
    check_finite_in,
)
from converters.png import MapImage, encode_pgm, encode_png, read_image
from mcl.types import OccupancyGrid

MODES = ("trinary", "scale", "raw")
SAVER_UNKNOWN = 205
"""The pixel map_saver writes for an unknown cell (occ = 50/255 = 0.196)."""
DEFAULT_OCCUPIED_THRESH = 0.65
DEFAULT_FREE_THRESH = 0.196
YAW_TOLERANCE_RAD = 0.002
"""How far an origin yaw may be from a multiple of 90 degrees (yaws written to 3 digits)."""

_REQUIRED = ("image", "resolution", "origin")
_TRUE = ("true", "yes", "on", "y")
_FALSE = ("false", "no", "off", "n")
_SPECIAL_FLOATS = {".inf": math.inf, "+.inf": math.inf, "-.inf": -math.inf, ".nan": math.nan}


@dataclass(frozen=True)
class MapYaml:
    """The settings of a map YAML: image path, resolution (m/cell), origin (m, m, rad)."""

    image: Path
    resolution_m: float
    origin: tuple[float, float, float]
    negate: bool
    occupied_thresh: float
    free_thresh: float
    mode: str


def _unquote(path: Path, text: str, line_no: int) -> str:
    """Return a scalar without its quotes and trailing comment (YAML single/double quotes)."""
    text = text.strip()
    if text[:1] in ("'", '"'):
        q = text[0]
        pattern = r"'((?:[^']|'')*)'" if q == "'" else r'"((?:[^"\\]|\\.)*)"'
        m = re.match(pattern, text)
        if m is None:
            raise InputError(path, f"unterminated quoted value {text[:60]!r}", line_no)
        rest = text[m.end() :].strip()
        if rest and not rest.startswith("#"):
            raise InputError(path, f"text after a quoted value: {text[:60]!r}", line_no)
        body = m.group(1)
        if q == "'":
            return body.replace("''", "'")
        return re.sub(r"\\(.)", lambda e: {"t": "\t", "n": "\n"}.get(e[1], e[1]), body)
    return re.split(r"\s#", text, maxsplit=1)[0].strip()


def _parse_yaml(path: Path) -> dict[str, str | list[str]]:
    """Return the top-level ``key: value`` pairs of a map YAML; ``- item`` lists as lists."""
    try:
        text = path.read_bytes().decode("utf-8-sig")
    except FileNotFoundError:
        raise InputError(path, "no such map YAML") from None
    except IsADirectoryError:
        raise InputError(path, "map YAML is a directory, not a file") from None
    except UnicodeDecodeError:
        raise InputError(path, "map YAML is not text") from None
    except OSError as exc:
        raise InputError(path, f"cannot read map YAML: {exc.strerror or exc}") from None
    out: dict[str, str | list[str]] = {}
    top: int | None = None  # indentation of the top-level keys
    list_key: str | None = None  # a key with no value, which ``- item`` lines fill
    for line_no, raw in enumerate(text.splitlines(), start=1):
        stripped = raw.strip()
        if not stripped or stripped.startswith("#") or stripped in ("---", "..."):
            continue
        indent = len(raw) - len(raw.lstrip())
        if stripped == "-" or stripped.startswith("- "):
            if list_key is None:
                raise InputError(path, f"list item outside a list: {stripped[:60]!r}", line_no)
            items = out[list_key]
            assert isinstance(items, list)
            items.append(_unquote(path, stripped[1:], line_no))
            continue
        if top is not None and indent > top:
            continue  # nested under a key this reader does not use
        key, sep, value = stripped.partition(":")
        key = key.strip().strip("'\"")
        if not sep or not key:
            raise InputError(path, f"expected 'key: value', got {stripped[:60]!r}", line_no)
        top = indent if top is None else top
        scalar = _unquote(path, value, line_no)
        if scalar or value.strip()[:1] in ("'", '"'):
            out[key], list_key = scalar, None
        else:  # no value: a block list may follow
            out[key], list_key = [], key
    missing = [k for k in _REQUIRED if k not in out]
    if missing:
        raise InputError(path, f"map YAML lacks {', '.join(missing)}")
    return out


def _scalar(path: Path, fields: dict[str, str | list[str]], key: str) -> str:
    """Return a scalar YAML field, or raise InputError for a list."""
    value = fields[key]
    if isinstance(value, list):
        if value:
            raise InputError(path, f"{key} must be a single value, not a list")
        return ""  # ``key:`` with nothing after it
    return value


def _float(text: str) -> float:
    """Parse a YAML float (``.inf`` / ``.nan`` included); raise ValueError if it is none."""
    return _SPECIAL_FLOATS[text.lower()] if text.lower() in _SPECIAL_FLOATS else float(text)


def _number(path: Path, fields: dict[str, str | list[str]], key: str, default: float) -> float:
    """Return a numeric YAML field (``default`` when absent), or raise InputError."""
    if key not in fields:
        return default
    text = _scalar(path, fields, key)
    try:
        return _float(text)
    except ValueError:
        raise InputError(path, f"{key} is not a number: {text[:60]!r}") from None


def _origin(path: Path, value: str | list[str]) -> tuple[float, float, float]:
    """Parse ``[x, y, yaw]`` (flow or block list)."""
    text = value if isinstance(value, str) else "[" + ", ".join(value) + "]"
    inner = text.strip()
    if not (inner.startswith("[") and inner.endswith("]")):
        raise InputError(path, f"origin must be [x, y, yaw], got {text[:60]!r}")
    parts = [p.strip().strip("'\"") for p in inner[1:-1].split(",")]
    try:
        x, y, yaw = (_float(p) for p in parts)
    except ValueError:
        raise InputError(path, f"origin must be [x, y, yaw], got {text[:60]!r}") from None
    if not all(check_finite_in(v, -MAX_ABS_POSITION_M, MAX_ABS_POSITION_M) for v in (x, y, yaw)):
        raise InputError(
            path, f"origin [{x:g}, {y:g}, {yaw:g}] is not finite or beyond {MAX_ABS_POSITION_M:g} m"
        )
    return x, y, yaw


def _negate(path: Path, fields: dict[str, str | list[str]]) -> bool:
    """Parse ``negate`` as map_server does: an integer (non-zero is true) or a YAML bool."""
    if "negate" not in fields:
        return False
    text = _scalar(path, fields, "negate")
    if text.lower() in _TRUE + _FALSE:
        return text.lower() in _TRUE
    try:
        return int(text) != 0
    except ValueError:
        raise InputError(path, f"negate must be 0, 1, true or false, got {text[:60]!r}") from None


def parse_map_yaml(yaml_path: str | os.PathLike[str]) -> MapYaml:
    """Parse and check a map_server YAML; the image path is resolved from the YAML's folder."""
    path = Path(yaml_path)
    fields = _parse_yaml(path)
    resolution = _number(path, fields, "resolution", math.nan)
    if not check_finite_in(resolution, MIN_RESOLUTION_M, MAX_RESOLUTION_M):
        raise InputError(
            path,
            f"resolution {resolution:g} m is outside [{MIN_RESOLUTION_M:g}, "
            f"{MAX_RESOLUTION_M:g}] m",
        )
    origin = _origin(path, fields["origin"])
    occupied = _number(path, fields, "occupied_thresh", DEFAULT_OCCUPIED_THRESH)
    free = _number(path, fields, "free_thresh", DEFAULT_FREE_THRESH)
    for key, value in (("occupied_thresh", occupied), ("free_thresh", free)):
        if not check_finite_in(value, 0.0, 1.0):
            raise InputError(path, f"{key} {value:g} is outside [0, 1]")
    mode = _scalar(path, fields, "mode").lower() if "mode" in fields else "trinary"
    if mode not in MODES:
        raise InputError(path, f"mode {mode!r} is not trinary, scale or raw")
    if mode == "scale" and not free < occupied:
        raise InputError(
            path,
            f"scale mode needs free_thresh ({free:g}) below occupied_thresh ({occupied:g}): "
            "map_server divides by their difference",
        )
    image = _scalar(path, fields, "image")
    if not image:
        raise InputError(path, "image is empty")
    return MapYaml(
        image=path.parent / image,
        resolution_m=resolution,
        origin=origin,
        negate=_negate(path, fields),
        occupied_thresh=occupied,
        free_thresh=free,
        mode=mode,
    )


def _percent(count: int, total: int) -> str:
    """Format count / total as a percentage with two significant digits or so."""
    pct = 100.0 * count / total
    return f"{pct:.0f}%" if pct >= 9.95 else f"{pct:.1f}%" if pct >= 0.95 else f"{pct:.2g}%"


def _saver_unknown_warning(
    cfg: MapYaml, image: MapImage, occ: NDArray[np.float64], unknown: NDArray[np.bool_]
) -> str | None:
    """Return one line when the rules read map_saver's unknown pixel 205 as not unknown."""
    value = 255 - SAVER_UNKNOWN if cfg.negate else SAVER_UNKNOWN
    if cfg.mode == "raw" or (value * image.maxval) % 255:
        return None
    if cfg.mode == "scale" and image.alpha is not None:
        return None  # the image can mark unknown cells transparent: an opaque 205 is known
    hit = (image.color == value * image.maxval // 255).all(axis=2) & ~unknown
    count = int(np.count_nonzero(hit))
    if count == 0:
        return None
    share = f"{_percent(count, hit.size)} of the map's cells"
    pixel = f"pixel {value} (map_saver's unknown{', negated' if cfg.negate else ''})"
    p = occ[hit]
    n_free = int(np.count_nonzero(p < cfg.free_thresh))
    n_occupied = int(np.count_nonzero(p > cfg.occupied_thresh))
    averaged = cfg.mode == "trinary" and image.alpha is not None
    if averaged:
        pixel += " with its alpha averaged in, as trinary mode does,"
    if cfg.mode == "scale":
        if n_free >= max(n_occupied, 1):
            how = f"with free_thresh {cfg.free_thresh:g} reads opaque {pixel} as free"
        elif n_occupied:
            how = f"with occupied_thresh {cfg.occupied_thresh:g} reads opaque {pixel} as occupied"
        else:
            level = (p - cfg.free_thresh) / (cfg.occupied_thresh - cfg.free_thresh)
            how = f"reads opaque {pixel} as known, occupancy {float(level.max()):.2g}"
        return (
            f"scale mode {how}: {share}; use mode: trinary, or make those pixels transparent "
            "in a PNG, to keep them unknown"
        )
    if n_free >= n_occupied:
        limit = math.floor(float(p.min()) * 1000.0) / 1000.0
        return (
            f"free_thresh {cfg.free_thresh:g} reads {pixel} as free: {share}; "
            f"set free_thresh to {limit:.3f} or less to keep them unknown (as read, rays pass "
            f"through them, and at P(occupied) {float(p.max()):.3f}, above the default "
            "init_max_occupancy, no particle starts in them)"
        )
    limit = math.ceil(float(p.max()) * 1000.0) / 1000.0
    return (
        f"occupied_thresh {cfg.occupied_thresh:g} reads {pixel} as occupied: {share}; "
        f"set occupied_thresh to {limit:.3f} or more to keep them unknown"
    )


def apply_map_rules(
    cfg: MapYaml, image: MapImage
) -> tuple[NDArray[np.float64], NDArray[np.bool_], tuple[str, ...]]:
    """Return (rows, columns) occupancy, unknown mask and warnings by map_server's rules."""
    color = image.color
    total = (
        color[..., 0].astype(np.int64) * 3
        if color.shape[2] == 1
        else color.sum(axis=2, dtype=np.int64)
    )
    full = 3 * image.maxval  # the sum of three channels at full scale
    warnings: list[str] = []
    if cfg.mode == "raw":
        percent = (total * 510 + full) // (2 * full)  # round(level / maxval * 255)
        unknown = percent > 100
        occupancy = np.where(unknown, 1.0, percent / 100.0)
        if cfg.negate:
            warnings.append(
                "negate is ignored in raw mode, as Nav2's map_server does "
                "(ROS 1's map_server inverts raw pixels)"
            )
        return occupancy, unknown, tuple(warnings)
    if cfg.mode == "trinary" and image.alpha is not None:
        total = total + image.alpha
        full += image.maxval
    occ = (total if cfg.negate else full - total) / float(full)
    occupied = occ > cfg.occupied_thresh
    free = ~occupied & (occ < cfg.free_thresh)
    if cfg.mode == "trinary":
        # A free cell is 0, but one that map_saver's own thresholds would not call free (its
        # unknown 205 under a free_thresh above 0.196) keeps its pixel's probability: it lets
        # rays through but stays out of global initialization (mcl's init_max_occupancy), so a
        # huge unmapped outside holds no particle.
        unknown = ~(occupied | free)
        saver_free = occ < DEFAULT_FREE_THRESH
        occupancy = np.where(occupied | unknown, 1.0, np.where(saver_free, 0.0, occ))
    else:  # scale: only transparency makes a cell unknown
        if image.alpha is None:
            unknown = np.zeros(occ.shape, dtype=np.bool_)
        else:
            unknown = image.alpha != image.maxval
        span = cfg.occupied_thresh - cfg.free_thresh
        scaled = np.clip((occ - cfg.free_thresh) / span, 0.0, 1.0)
        occupancy = np.where(occupied | unknown, 1.0, np.where(free, 0.0, scaled))
    warning = _saver_unknown_warning(cfg, image, occ, unknown)
    if warning is not None:
        warnings.append(warning)
    return occupancy, unknown, tuple(warnings)


def _rotate(
    cfg: MapYaml, occupancy: NDArray[np.float64], unknown: NDArray[np.bool_], path: Path
) -> tuple[NDArray[np.float64], NDArray[np.bool_], float, float, tuple[str, ...]]:
    """Turn [ix, iy] arrays by the origin's yaw (a multiple of 90 degrees); return the origin."""
    x0, y0, yaw = cfg.origin
    quarter = round(yaw / (math.pi / 2))
    residual = yaw - quarter * math.pi / 2
    if abs(residual) > YAW_TOLERANCE_RAD:
        raise InputError(
            path,
            f"origin yaw {yaw:g} rad is not a multiple of 90 degrees: the cells would not "
            "line up with the map frame's axes (set it to 0 if the map is not meant to turn)",
        )
    warnings: tuple[str, ...] = ()
    nx, ny = occupancy.shape
    width_m, height_m = nx * cfg.resolution_m, ny * cfg.resolution_m
    if residual and abs(residual) * math.hypot(width_m, height_m) > cfg.resolution_m / 2:
        warnings = (
            f"origin yaw {yaw:g} rad is read as {90 * quarter} degrees (the far corner moves "
            f"{abs(residual) * math.hypot(width_m, height_m):.2g} m)",
        )
    k = quarter % 4
    if k == 0:
        return occupancy, unknown, x0, y0, warnings
    c, s = ((1, 0), (0, 1), (-1, 0), (0, -1))[k]
    corners = [(c * u - s * v, s * u + c * v) for u in (0.0, width_m) for v in (0.0, height_m)]
    x_min = x0 + min(p[0] for p in corners)
    y_min = y0 + min(p[1] for p in corners)
    return np.rot90(occupancy, k), np.rot90(unknown, k), x_min, y_min, warnings


def check_has_free_cell(
    path: object, occupancy: NDArray[np.float64], unknown: NDArray[np.bool_]
) -> None:
    """Raise InputError unless some known cell is more likely free than occupied."""
    if not ((occupancy < 0.5) & ~unknown).any():
        raise InputError(path, "the map has no free cell (every cell is occupied or unknown)")


def load_ros_map(yaml_path: str | os.PathLike[str]) -> tuple[OccupancyGrid, tuple[str, ...]]:
    """Read a map_server map (YAML + image) into an [ix, iy] OccupancyGrid and its warnings."""
    path = Path(yaml_path)
    cfg = parse_map_yaml(path)
    if not cfg.image.exists():
        raise InputError(
            path,
            f"map image {cfg.image} not found (a relative image path is taken from the "
            "YAML's folder)",
        )
    image = read_image(cfg.image)
    occupancy, unknown, warnings = apply_map_rules(cfg, image)
    # image rows run from the top (max y) down; columns are x: [row, col] -> [ix, iy]
    occupancy, unknown = occupancy[::-1].T, unknown[::-1].T
    occupancy, unknown, x0, y0, turned = _rotate(cfg, occupancy, unknown, path)
    check_has_free_cell(path, occupancy, unknown)
    grid = OccupancyGrid(
        occupancy=np.ascontiguousarray(occupancy),
        unknown=np.ascontiguousarray(unknown),
        resolution_m=cfg.resolution_m,
        origin_x_m=x0,
        origin_y_m=y0,
    )
    return grid, warnings + turned


def read_ros_map(yaml_path: str | os.PathLike[str]) -> OccupancyGrid:
    """Read a ROS map_server map (YAML + image) into an OccupancyGrid indexed [ix, iy]."""
    return load_ros_map(yaml_path)[0]


def write_ros_map(
    grid: OccupancyGrid,
    yaml_path: str | os.PathLike[str],
    *,
    mode: str = "scale",
    free_thresh: float | None = None,
    occupied_thresh: float | None = None,
    image: str = "pgm",
) -> Path:
    """Write ``grid`` as a map_server map (YAML + image beside it, atomically); return the YAML.

    ``trinary``: map_saver's pixels, 0 occupied / 254 free / 205 unknown, from the cell's
    percentage against the thresholds (default 0.65 / 0.196). ``scale``: the occupancy as a
    gray level between the thresholds (default 1.0 / 0.0, exact to 1/255), unknown cells
    transparent, so unknown needs ``image="png"`` (RGBA, as Nav2's map_saver writes scale
    maps). ``raw``: the percentage as the pixel, 255 for unknown. Reading the files back with
    map_server's rules (``read_ros_map``) gives the same cells.
    """
    if mode not in MODES:
        raise ValueError(f"mode must be one of {MODES}, got {mode!r}")
    if image not in ("pgm", "png"):
        raise ValueError(f"image must be 'pgm' or 'png', got {image!r}")
    scale = mode == "scale"
    occ_t = occupied_thresh if occupied_thresh is not None else 1.0 if scale else 0.65
    free_t = free_thresh if free_thresh is not None else 0.0 if scale else 0.196
    # scale: any 0 <= free < occupied <= 1; trinary: pixel 254 (occ 1/255) must read back as
    # free and pixel 0 (occ 1) as occupied
    fits = 0.0 <= free_t < occ_t <= 1.0 if scale else 1.0 / 255.0 < free_t < occ_t < 1.0
    if not fits:
        raise ValueError(f"thresholds free {free_t} / occupied {occ_t} do not round-trip")
    occ = np.clip(np.asarray(grid.occupancy, dtype=np.float64), 0.0, 1.0)
    unknown = np.asarray(grid.unknown, dtype=np.bool_)
    if mode == "trinary":  # map_saver: cell percentage against the rounded thresholds
        percent = np.rint(occ * 100.0)
        pixels = np.full(occ.shape, SAVER_UNKNOWN, dtype=np.uint8)
        pixels[percent >= round(occ_t * 100.0)] = 0
        pixels[percent <= round(free_t * 100.0)] = 254
        pixels[unknown] = SAVER_UNKNOWN
    elif mode == "raw":
        pixels = np.rint(occ * 100.0).astype(np.uint8)
        pixels[unknown] = 255
    else:
        level = free_t + occ * (occ_t - free_t)
        pixels = np.rint(255.0 - level * 255.0).astype(np.uint8)
        if unknown.any() and image == "pgm":
            raise ValueError(
                "scale mode keeps unknown cells only as transparency: pass image='png' "
                "or mode='trinary'"
            )
        pixels[unknown] = SAVER_UNKNOWN
    rows = np.ascontiguousarray(pixels.T[::-1])  # [ix, iy] -> [row from the top, column]
    if scale and image == "png":
        alpha = np.where(unknown.T[::-1], 0, 255).astype(np.uint8)
        data = encode_png(np.stack([rows, rows, rows, alpha], axis=-1))
    else:
        data = encode_png(rows) if image == "png" else encode_pgm(rows)
    path = Path(yaml_path)
    image_path = path.with_suffix("." + image)
    if image_path == path:
        raise ValueError(f"the YAML path {path} would be the image's path too")
    # float(): a NumPy scalar's repr is not a YAML number
    text = (
        f"image: {image_path.name}\n"
        f"mode: {mode}\n"
        f"resolution: {float(grid.resolution_m)!r}\n"
        f"origin: [{float(grid.origin_x_m)!r}, {float(grid.origin_y_m)!r}, 0.0]\n"
        "negate: 0\n"
        f"occupied_thresh: {float(occ_t)!r}\n"
        f"free_thresh: {float(free_t)!r}\n"
    )
    with atomic_path(image_path) as tmp:
        tmp.write_bytes(data)
    with atomic_path(path) as tmp:
        tmp.write_text(text)
    return path
