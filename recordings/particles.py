"""Per-step snapshots of the particle cloud, thinned to at most K particles for recordings.

The filter keeps N particles; a recording keeps K of them per step, picked by index with a
stride of N / K and a per-step offset from a fixed low-discrepancy sequence (deterministic and
independent of the filter's random generator, so recording never changes a run). After
resampling the set holds copies in proportion to the pre-resampling weights, so picking by
index represents the posterior. Each kept particle carries its *mass*: N times the total
weight of the particles at exactly its pose (1 = an average particle), so that a pose with many
copies shows as heavy even though resampling left every copy with the same weight.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from mcl.filter import ParticleFilter
from mcl.particles import Particles
from mcl.types import F32, F64, I64

_GOLDEN = (math.sqrt(5.0) - 1.0) / 2.0


def thinning_indices(n: int, k: int, step: int) -> I64:
    """Return the sorted indices (min(n, k),) of the particles kept at ``step``."""
    if n <= k:
        return np.arange(n, dtype=np.int64)
    offset = (step * _GOLDEN) % 1.0
    idx = np.floor((np.arange(k) + offset) * (n / k)).astype(np.int64)
    out: I64 = np.minimum(idx, n - 1)
    return out


def particle_mass(x: F64, weights: F64, *, copies: bool = True) -> F64:
    """Return each particle's relative mass: N x the total weight of the particles at its pose.

    With ``copies``, runs of bitwise-equal x are taken as copies of one pose: resampling makes
    them, and every resampler returns its ancestor indices in non-decreasing order (the
    resamplers' contract, mcl.resampling), so copies are adjacent. Without, each particle is its
    own pose (mass = N x weight).
    """
    n = x.shape[0]
    if not copies or n == 0:
        out: F64 = weights * n
        return out
    new = np.empty(n, dtype=np.bool_)
    new[0] = True
    np.not_equal(x[1:], x[:-1], out=new[1:])
    group = np.cumsum(new) - 1
    total = np.bincount(group, weights=weights)
    mass: F64 = total[group] * n
    return mass


@dataclass
class ParticleHistory:
    """Thinned particle clouds of every step: call ``add`` from the filter's ``on_step``.

    ``x``, ``y``, ``theta`` (float32/float32/float32) and ``mass`` (float32) of all kept
    particles, concatenated over steps; ``lengths`` (S,) how many each step kept. The poses of
    augmented MCL's challenger cloud, while there is one, are kept apart: ``challenger_xy``
    float32 (sum(challenger_lengths), 2), at most a quarter of ``max_particles`` per step.
    """

    max_particles: int
    _x: list[F32] = field(default_factory=list, repr=False)
    _y: list[F32] = field(default_factory=list, repr=False)
    _theta: list[F32] = field(default_factory=list, repr=False)
    _mass: list[F32] = field(default_factory=list, repr=False)
    _injected: list[NDArray[np.bool_]] = field(default_factory=list, repr=False)
    _lengths: list[int] = field(default_factory=list, repr=False)
    _last: Particles | None = field(default=None, repr=False)
    _cxy: list[F32] = field(default_factory=list, repr=False)

    def __post_init__(self) -> None:
        if self.max_particles < 1:
            raise ValueError(f"max_particles must be >= 1, got {self.max_particles}")

    def __len__(self) -> int:
        return len(self._lengths)

    def add(self, step: int, pf: ParticleFilter) -> None:
        """Keep up to ``max_particles`` particles of the filter's current set (copies).

        A step that left the set untouched (the motion gate held it) repeats the last snapshot.
        """
        p = pf.particles
        self._add_challenger(step, getattr(pf, "challenger", None))
        if p is self._last and self._lengths:
            for parts in (self._x, self._y, self._theta, self._mass):
                parts.append(parts[-1])
            self._injected.append(np.zeros_like(self._injected[-1]))
            self._lengths.append(self._lengths[-1])
            return
        self._last = p
        n = len(p)
        idx = thinning_indices(n, self.max_particles, step)
        # Only a resampling step leaves copies (motion noise separates them again).
        resampled = pf.last_health is not None and pf.last_health.resampled
        mass = particle_mass(p.x, p.weights(), copies=resampled)[idx]
        self._x.append(p.x[idx].astype(np.float32))
        self._y.append(p.y[idx].astype(np.float32))
        self._theta.append(p.theta[idx].astype(np.float32))
        self._mass.append(mass.astype(np.float32))
        inj = pf.injected if pf.injected.shape[0] == n else np.zeros(n, dtype=np.bool_)
        self._injected.append(inj[idx].copy())
        self._lengths.append(int(idx.shape[0]))

    def _add_challenger(self, step: int, c: Particles | None) -> None:
        """Keep up to a quarter of ``max_particles`` poses of the challenger cloud (or none)."""
        if c is None:
            self._cxy.append(np.zeros((0, 2), dtype=np.float32))
            return
        idx = thinning_indices(len(c), max(1, self.max_particles // 4), step)
        self._cxy.append(np.stack([c.x[idx], c.y[idx]], axis=1).astype(np.float32))

    @property
    def challenger_lengths(self) -> I64:
        """Return int64 (S,) the number of challenger poses kept per step (0: none)."""
        return np.asarray([a.shape[0] for a in self._cxy], dtype=np.int64)

    @property
    def challenger_xy(self) -> F32:
        """Return float32 (sum(challenger_lengths), 2) x_m, y_m of the kept challenger poses."""
        out: F32 = np.concatenate(self._cxy) if self._cxy else np.zeros((0, 2), np.float32)
        return out

    @property
    def lengths(self) -> I64:
        """Return int64 (S,) the number of particles kept per step."""
        return np.asarray(self._lengths, dtype=np.int64)

    def _cat(self, parts: list[F32]) -> F32:
        out: F32 = np.concatenate(parts) if parts else np.zeros(0, dtype=np.float32)
        return out

    @property
    def x(self) -> F32:
        """Return float32 (sum(lengths),) x_m of all kept particles."""
        return self._cat(self._x)

    @property
    def y(self) -> F32:
        """Return float32 (sum(lengths),) y_m of all kept particles."""
        return self._cat(self._y)

    @property
    def theta(self) -> F32:
        """Return float32 (sum(lengths),) theta_rad of all kept particles."""
        return self._cat(self._theta)

    @property
    def mass(self) -> F32:
        """Return float32 (sum(lengths),) relative mass (1 = uniform weight) of kept particles."""
        return self._cat(self._mass)

    @property
    def injected(self) -> NDArray[np.bool_]:
        """Return bool (sum(lengths),): kept particles injected at random on their step."""
        if not self._injected:
            return np.zeros(0, dtype=np.bool_)
        return np.concatenate(self._injected)

    def step(self, i: int) -> tuple[F32, F32, F32, F32]:
        """Return (x, y, theta, mass) of the particles kept at step ``i``."""
        return self._x[i], self._y[i], self._theta[i], self._mass[i]
