"""Landmark positions, a pose and exact measurements shared by the landmark tests."""

from __future__ import annotations

import math

import numpy as np

from mcl.landmarks.map import LandmarkMap
from mcl.particles import Particles
from mcl.sensors.landmark import LandmarkScan

LM_XY = np.array([[1.0, 1.0], [9.0, 1.5], [8.5, 9.0], [1.5, 8.5]])


TRUE_POSE = np.array([4.2, 3.7, 0.6])


def particles_at(poses: np.ndarray) -> Particles:
    p = np.asarray(poses, dtype=np.float64).reshape(-1, 3)
    n = p.shape[0]
    return Particles(
        np.ascontiguousarray(p[:, 0]), np.ascontiguousarray(p[:, 1]),
        np.ascontiguousarray(p[:, 2]), np.full(n, -math.log(n)),
    )  # fmt: skip


def exact_scan(lmap: LandmarkMap, pose: np.ndarray, bearing: bool) -> LandmarkScan:
    dx, dy = lmap.x_m - pose[0], lmap.y_m - pose[1]
    b = np.arctan2(dy, dx) - pose[2]
    b = (b + math.pi) % (2 * math.pi) - math.pi
    n = len(lmap)
    return LandmarkScan.of(np.arange(n), np.hypot(dx, dy), b if bearing else np.full(n, np.nan))
