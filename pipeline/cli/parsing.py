"""Parse the text values of command-line options (scan slices, poses, seeds, choices)."""

from __future__ import annotations

import math

from converters.errors import InputError

__all__ = ["parse_estimate", "parse_pose", "parse_scan_range", "parse_seeds"]


def parse_scan_range(text: str) -> tuple[int, int | None]:
    """Return (start, stop) of ``START:STOP`` (either may be empty) or ``N`` (first N scans)."""
    try:
        if ":" not in text:
            return 0, int(text)
        a, b = text.split(":", 1)
        return (int(a) if a.strip() else 0, int(b) if b.strip() else None)
    except ValueError:
        raise InputError("--scans", f"expected START:STOP or N, got {text!r}") from None


def parse_pose(text: str) -> tuple[float, float, float]:
    """Return (x_m, y_m, theta_rad) of ``X,Y,THETA``."""
    parts = text.replace(" ", "").split(",")
    try:
        values = [float(p) for p in parts]
    except ValueError:
        values = []
    if len(values) != 3 or not all(math.isfinite(v) for v in values):
        raise InputError("--initial-pose", f"expected X,Y,THETA (m, m, rad), got {text!r}")
    return (values[0], values[1], values[2])


def parse_estimate(text: str) -> str:
    """Return the --estimate choice ("smoothed" or "online")."""
    from pipeline.run import ESTIMATES

    if text not in ESTIMATES:
        raise InputError("--estimate", f"expected one of {', '.join(ESTIMATES)}, got {text!r}")
    return text


def parse_seeds(text: str) -> tuple[int, ...]:
    """Return the seeds of ``"0-19"``, ``"3"`` or ``"0,2,5-9"`` (inclusive ranges), in order."""
    seeds: list[int] = []
    try:
        for part in text.replace(" ", "").split(","):
            if not part:
                continue
            if "-" in part[1:]:
                a, b = part.split("-", 1) if not part.startswith("-") else (part, "")
                lo, hi = int(a), int(b)
                if hi < lo:
                    raise ValueError
                seeds.extend(range(lo, hi + 1))
            else:
                seeds.append(int(part))
    except ValueError:
        raise InputError(
            "--seeds", f"expected N, A-B or a comma list of them, got {text!r}"
        ) from None
    if not seeds or min(seeds) < 0:
        raise InputError("--seeds", f"expected non-negative seeds, got {text!r}")
    return tuple(dict.fromkeys(seeds))
