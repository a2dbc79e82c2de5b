"""Localization from ranges (and optional bearings) to known landmarks, on the shared filter.

The robot measures the range (and optionally the bearing) to landmarks whose positions and ids
are known (known correspondence). Each particle's weight is the product of one Gaussian per
measured landmark (Thrun, Burgard, Fox 2005, Table 6.4, ``landmark_model_known_correspondence``;
the seed's steps 4-6), computed as a sum of log-likelihoods. Everything else is the laser
filter's: the odometry motion model (mcl.motion), resamplers (mcl.resample), policies
(mcl.policy) and estimators (mcl.estimate), through ``mcl.filter.ParticleFilter``.

Against particle impoverishment, ``roughening`` (Gordon, Salmond, Smith 1993, sec. 4.1) adds
Gaussian jitter after each resampling, sigma_d = K * E_d * N^(-1/d) per state component d, with
E_d the extent of the particle cloud in that component and d = 3.

How a landmark measurement travels through ``ParticleFilter.update(control, scan)``:
``LandmarkScan`` is a ``Scan`` (no beams) carrying the landmark indices, ranges and bearings
of one step; ``LandmarkModel`` implements the ``SensorLike`` protocol on it, and
``LandmarkFilter`` (a ParticleFilter) adds roughening and a landmark agreement health signal.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numba import njit, prange

from mcl.estimate import Estimate, EstimatorParams
from mcl.filter import (
    AgreementMap,
    Control,
    FilterConfig,
    FreeSpace,
    ParticleFilter,
    Particles,
    Scan,
    init_gaussian,
    init_uniform_free,
)
from mcl.kld import KldParams
from mcl.localize import RunResult
from mcl.motion import OdometryMotionParams, wrap_angle
from mcl.types import F64, I64, OccupancyGrid

# ---------------------------------------------------------------------------------------------
# Map and measurements
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class LandmarkMap:
    """Known landmarks in the map frame: ``x_m``, ``y_m`` float64 (L,), unique ``ids`` int64 (L,).

    ``grid`` (optional) is the map's free/obstacle cells (P(occupied), as the laser maps): global
    initialization samples its free cells, and particles outside them can be penalized.
    """

    x_m: F64
    y_m: F64
    ids: I64
    grid: OccupancyGrid | None = None

    def __post_init__(self) -> None:
        n = self.x_m.shape[0]
        if self.x_m.ndim != 1 or self.y_m.shape != (n,) or self.ids.shape != (n,):
            raise ValueError("x_m, y_m and ids must be 1D arrays of the same length")
        if not (np.all(np.isfinite(self.x_m)) and np.all(np.isfinite(self.y_m))):
            raise ValueError("landmark positions must be finite")
        if np.unique(self.ids).shape[0] != n:
            raise ValueError("landmark ids must be unique")
        if n and int(self.ids.min()) < 0:
            raise ValueError("landmark ids must be >= 0")

    @staticmethod
    def from_positions(
        xy: F64, ids: I64 | None = None, grid: OccupancyGrid | None = None
    ) -> LandmarkMap:
        """Return a map of landmarks at ``xy`` (L, 2) metres; ids default to 0 .. L - 1."""
        a = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
        i = np.arange(a.shape[0], dtype=np.int64) if ids is None else np.asarray(ids, np.int64)
        return LandmarkMap(np.ascontiguousarray(a[:, 0]), np.ascontiguousarray(a[:, 1]), i, grid)

    def __len__(self) -> int:
        return int(self.x_m.shape[0])

    def index_of(self, ids: np.ndarray) -> I64:
        """Return int64 (K,) positions of landmark ``ids`` (K,) in this map, -1 where unknown."""
        order = np.argsort(self.ids, kind="stable")
        sorted_ids = self.ids[order]
        q = np.asarray(ids, dtype=np.int64)
        pos = np.clip(np.searchsorted(sorted_ids, q), 0, max(len(self) - 1, 0))
        if len(self) == 0:
            return np.full(q.shape[0], -1, dtype=np.int64)
        found = sorted_ids[pos] == q
        out: I64 = np.where(found, order[pos], -1).astype(np.int64)
        return out

    def bounds_m(self, margin_m: float = 1.0) -> tuple[float, float, float, float]:
        """Return (x_min, y_min, x_max, y_max): the grid's extent, else the landmarks' + margin."""
        g = self.grid
        if g is not None:
            w, h = g.size_m
            return (g.origin_x_m, g.origin_y_m, g.origin_x_m + w, g.origin_y_m + h)
        if len(self) == 0:
            raise ValueError("a landmark map without landmarks or grid has no extent")
        return (
            float(self.x_m.min()) - margin_m, float(self.y_m.min()) - margin_m,
            float(self.x_m.max()) + margin_m, float(self.y_m.max()) + margin_m,
        )  # fmt: skip

    def free_space(self, max_occupancy: float, resolution_m: float = 0.1) -> FreeSpace:
        """Return the cells to initialize particles in: the grid's free cells, else the bounds."""
        if self.grid is not None:
            return FreeSpace.from_grid(self.grid, max_occupancy)
        x0, y0, x1, y1 = self.bounds_m()
        nx = max(1, math.ceil((x1 - x0) / resolution_m))
        ny = max(1, math.ceil((y1 - y0) / resolution_m))
        ix, iy = np.meshgrid(np.arange(nx), np.arange(ny), indexing="ij")
        return FreeSpace(
            ix.ravel().astype(np.int64), iy.ravel().astype(np.int64), resolution_m, x0, y0
        )


@dataclass(frozen=True)
class LandmarkSequence:
    """The landmark filter's input: S steps, each with an odometry pose and measurements.

    - ``t_ns``: int64 (S,) step times; ``odom``: float64 (S, 3) robot pose in the odometry
      frame at each step (x_m, y_m, theta_rad).
    - Measurements are ragged: step i owns entries ``start[i]:start[i + 1]`` (``start`` int64
      (S + 1,)) of ``ids`` int64 (M,) landmark ids, ``range_m`` float64 (M,) measured ranges
      and ``bearing_rad`` float64 (M,) bearings in the robot frame (counter-clockwise from the
      heading), NaN where the sensor gives none.
    - ``truth``: float64 (S, 3) true poses in the map frame (simulations), else None.
    """

    t_ns: I64
    odom: F64
    start: I64
    ids: I64
    range_m: F64
    bearing_rad: F64
    truth: F64 | None = None

    def __post_init__(self) -> None:
        s = self.t_ns.shape[0]
        if self.odom.shape != (s, 3):
            raise ValueError("odom must have shape (S, 3)")
        if self.start.shape != (s + 1,) or int(self.start[0]) != 0:
            raise ValueError("start must have shape (S + 1,) and start at 0")
        if np.any(np.diff(self.start) < 0):
            raise ValueError("start must be non-decreasing")
        m = int(self.start[-1])
        if self.ids.shape != (m,) or self.range_m.shape != (m,) or self.bearing_rad.shape != (m,):
            raise ValueError("ids, range_m and bearing_rad must have shape (start[-1],)")
        if self.truth is not None and self.truth.shape != (s, 3):
            raise ValueError("truth must have shape (S, 3)")

    def __len__(self) -> int:
        return int(self.t_ns.shape[0])

    @property
    def counts(self) -> I64:
        """Return int64 (S,): the number of measurements per step."""
        out: I64 = np.diff(self.start)
        return out

    @property
    def has_bearing(self) -> bool:
        """Return whether any measurement carries a bearing."""
        return bool(np.any(np.isfinite(self.bearing_rad)))

    def measurement(self, i: int) -> tuple[I64, F64, F64]:
        """Return (ids (K,), range_m (K,), bearing_rad (K,)) of step i (views)."""
        a, b = int(self.start[i]), int(self.start[i + 1])
        return self.ids[a:b], self.range_m[a:b], self.bearing_rad[a:b]

    def slice(self, begin: int, stop: int) -> LandmarkSequence:
        """Return the steps [begin, stop) as a new sequence (copies)."""
        begin, stop = max(begin, 0), min(stop, len(self))
        stop = max(stop, begin)
        a, b = int(self.start[begin]), int(self.start[stop])
        return LandmarkSequence(
            t_ns=self.t_ns[begin:stop].copy(),
            odom=self.odom[begin:stop].copy(),
            start=self.start[begin : stop + 1] - a,
            ids=self.ids[a:b].copy(),
            range_m=self.range_m[a:b].copy(),
            bearing_rad=self.bearing_rad[a:b].copy(),
            truth=None if self.truth is None else self.truth[begin:stop].copy(),
        )


@dataclass(frozen=True)
class LandmarkScan(Scan):
    """One step's landmark measurements as a beamless ``Scan`` for ``ParticleFilter.update``.

    ``index`` int64 (K,) landmark positions in the LandmarkMap (not ids), ``range_m`` float64
    (K,), ``bearing_rad`` float64 (K,) (NaN: no bearing). ``ranges_m`` is empty (B = 0).
    """

    index: I64
    range_m: F64
    bearing_rad: F64

    @staticmethod
    def of(index: I64, range_m: F64, bearing_rad: F64) -> LandmarkScan:
        """Return the scan of measurements (K,) to the landmarks at ``index`` (K,)."""
        return LandmarkScan(
            np.zeros(0), np.zeros(3), np.ascontiguousarray(index, dtype=np.int64),
            np.ascontiguousarray(range_m, dtype=np.float64),
            np.ascontiguousarray(bearing_rad, dtype=np.float64),
        )  # fmt: skip


# ---------------------------------------------------------------------------------------------
# Sensor model
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class LandmarkSensorParams:
    """Gaussian range-bearing landmark model (Thrun Table 6.4, known correspondence).

    - ``sigma_range_m``: std of the range noise, metres ("sigma_r").
    - ``sigma_bearing_rad``: std of the bearing noise, radians ("sigma_phi"); used for
      measurements that carry a bearing when ``use_bearing``.
    - ``use_bearing``: score bearings where the measurement has them (False: ranges only).
    - ``outside_free_penalty_nats``: subtracted from the log-likelihood of a particle whose
      centre is not in a free cell of the map's grid (P(occupied) < ``free_max_occupancy``),
      or is off the grid; 0 disables; no effect without a grid.
    - ``tempering``: exponent on the product of the landmark likelihoods (1 = plain Bayes).
    """

    sigma_range_m: float = 0.1
    sigma_bearing_rad: float = 0.05
    use_bearing: bool = True
    outside_free_penalty_nats: float = 10.0
    free_max_occupancy: float = 0.35
    tempering: float = 1.0

    def __post_init__(self) -> None:
        if not (self.sigma_range_m > 0 and self.sigma_bearing_rad > 0):
            raise ValueError("sigma_range_m and sigma_bearing_rad must be > 0")
        if not (self.outside_free_penalty_nats >= 0 and self.tempering > 0):
            raise ValueError("outside_free_penalty_nats >= 0 and tempering > 0 required")


@njit(cache=True, parallel=True)
def landmark_loglik(
    x: F64,
    y: F64,
    theta: F64,
    lx: F64,
    ly: F64,
    range_m: F64,
    bearing_rad: F64,
    sigma_range_m: float,
    sigma_bearing_rad: float,
    use_bearing: bool,
    free: np.ndarray,
    resolution_m: float,
    origin_x_m: float,
    origin_y_m: float,
    outside_penalty: float,
) -> F64:
    """Return sum_k log N(z_k; h_k(x_i), sigma^2) for particles (N,) and K measurements.

    ``lx``, ``ly`` (K,) are the measured landmarks' positions, ``range_m`` (K,) the ranges and
    ``bearing_rad`` (K,) the bearings (NaN: none); h is the range sqrt(dx^2 + dy^2) and the
    bearing atan2(dy, dx) - theta (wrapped). A particle whose cell in the uint8 (nx, ny)
    ``free`` mask is 0, or off it, loses ``outside_penalty`` nats (a (0, 0) mask: no check).
    """
    n = x.shape[0]
    k = lx.shape[0]
    out = np.empty(n)
    c_r = -math.log(sigma_range_m) - 0.5 * math.log(2.0 * math.pi)
    c_b = -math.log(sigma_bearing_rad) - 0.5 * math.log(2.0 * math.pi)
    inv_r = 1.0 / sigma_range_m
    inv_b = 1.0 / sigma_bearing_rad
    nx = free.shape[0]
    ny = free.shape[1]
    check = nx > 0 and ny > 0 and outside_penalty > 0.0
    for i in prange(n):
        s = 0.0
        for j in range(k):
            dx = lx[j] - x[i]
            dy = ly[j] - y[i]
            e = (range_m[j] - math.sqrt(dx * dx + dy * dy)) * inv_r
            s += c_r - 0.5 * e * e
            b = bearing_rad[j]
            if use_bearing and b == b:
                eb = wrap_angle(b - (math.atan2(dy, dx) - theta[i])) * inv_b
                s += c_b - 0.5 * eb * eb
        if check:
            cx = int(math.floor((x[i] - origin_x_m) / resolution_m))
            cy = int(math.floor((y[i] - origin_y_m) / resolution_m))
            if not (0 <= cx < nx and 0 <= cy < ny) or free[cx, cy] == 0:
                s -= outside_penalty
        out[i] = s
    return out


@dataclass
class LandmarkModel:
    """The landmark sensor model bound to a map; implements ``mcl.filter.SensorLike``."""

    params: LandmarkSensorParams
    landmarks: LandmarkMap
    name: str = "landmarks"

    def __post_init__(self) -> None:
        g = self.landmarks.grid
        if g is None:
            self.free = np.zeros((0, 0), dtype=np.uint8)
            self.geometry = (1.0, 0.0, 0.0)
        else:
            mask = g.free_mask(self.params.free_max_occupancy)
            self.free = np.ascontiguousarray(mask, dtype=np.uint8)
            self.geometry = (g.resolution_m, g.origin_x_m, g.origin_y_m)

    def log_likelihood(self, particles: Particles, scan: Scan, converged: bool = True) -> F64:
        """Return tempering x sum_k log p(z_k | x) for N particles, float64 (N,).

        ``scan`` must be a LandmarkScan; measurements of unknown landmarks (index -1) are
        ignored; with no measurement every particle scores the same (0 plus any penalty).
        """
        if not isinstance(scan, LandmarkScan):
            raise TypeError("LandmarkModel needs a LandmarkScan")
        keep = scan.index >= 0
        idx = scan.index[keep]
        lm = self.landmarks
        p = particles
        res, ox, oy = self.geometry
        ll = landmark_loglik(
            p.x, p.y, p.theta, np.ascontiguousarray(lm.x_m[idx]),
            np.ascontiguousarray(lm.y_m[idx]), np.ascontiguousarray(scan.range_m[keep]),
            np.ascontiguousarray(scan.bearing_rad[keep]), self.params.sigma_range_m,
            self.params.sigma_bearing_rad, self.params.use_bearing, self.free, res, ox, oy,
            self.params.outside_free_penalty_nats,
        )  # fmt: skip
        out: F64 = self.params.tempering * ll
        return out

    def agreement(self, pose: F64, scan: LandmarkScan, n_sigma: float = 3.0) -> float:
        """Return the share of measured ranges within n_sigma sigma_range_m of the pose's (3,)."""
        keep = scan.index >= 0
        if not keep.any():
            return float("nan")
        idx = scan.index[keep]
        pred = np.hypot(self.landmarks.x_m[idx] - pose[0], self.landmarks.y_m[idx] - pose[1])
        ok = np.abs(scan.range_m[keep] - pred) <= n_sigma * self.params.sigma_range_m
        return float(ok.mean())


# ---------------------------------------------------------------------------------------------
# Roughening
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class RougheningParams:
    """Roughening after resampling (Gordon, Salmond, Smith 1993, sec. 4.1).

    Each resampled particle gets N(0, sigma_d^2) added to x, y and theta, with
    sigma_d = ``k`` * E_d * N^(-1/3), E_d the extent (max - min) of the resampled cloud in that
    component (heading: of its deviations from the circular mean), N the particle count.

    - ``enabled``: apply roughening (off: the plain bootstrap filter).
    - ``k``: Gordon's tuning constant K (dimensionless; the paper uses 0.2).
    - ``max_sigma_m`` / ``max_sigma_rad``: caps on the jitter (metres, radians), so a cloud
      still spread over the map is not blown further apart; None: no cap.
    """

    enabled: bool = False
    k: float = 0.2
    max_sigma_m: float | None = 0.5
    max_sigma_rad: float | None = 0.5

    def __post_init__(self) -> None:
        if not (math.isfinite(self.k) and self.k >= 0):
            raise ValueError(f"k must be finite and >= 0, got {self.k}")
        for name in ("max_sigma_m", "max_sigma_rad"):
            v = getattr(self, name)
            if v is not None and not v >= 0:
                raise ValueError(f"{name} must be >= 0 or None, got {v}")


@njit(cache=True, parallel=True)
def jitter_poses(x: F64, y: F64, theta: F64, noise: F64, sigma: F64) -> tuple[F64, F64, F64]:
    """Return new (x, y, theta) (N,) = old + sigma (3,) * noise (N, 3), heading wrapped."""
    n = x.shape[0]
    nx = np.empty(n)
    ny = np.empty(n)
    nt = np.empty(n)
    for i in prange(n):
        nx[i] = x[i] + sigma[0] * noise[i, 0]
        ny[i] = y[i] + sigma[1] * noise[i, 1]
        nt[i] = wrap_angle(theta[i] + sigma[2] * noise[i, 2])
    return nx, ny, nt


def roughening_sigma(p: Particles, params: RougheningParams) -> F64:
    """Return float64 (3,) the roughening std (m, m, rad) of particle set ``p`` (Gordon 1993)."""
    n = len(p)
    mean_t = math.atan2(float(np.sin(p.theta).mean()), float(np.cos(p.theta).mean()))
    dt = (p.theta - mean_t + math.pi) % (2.0 * math.pi) - math.pi
    extent = np.array([np.ptp(p.x), np.ptp(p.y), np.ptp(dt)], dtype=np.float64)
    sigma: F64 = params.k * extent * n ** (-1.0 / 3.0)
    if params.max_sigma_m is not None:
        sigma[:2] = np.minimum(sigma[:2], params.max_sigma_m)
    if params.max_sigma_rad is not None:
        sigma[2] = min(float(sigma[2]), params.max_sigma_rad)
    return sigma


def roughen(p: Particles, params: RougheningParams, rng: np.random.Generator) -> Particles:
    """Return a roughened copy of ``p`` (weights kept); noise drawn from ``rng``."""
    sigma = roughening_sigma(p, params)
    noise = rng.standard_normal((len(p), 3))
    x, y, t = jitter_poses(p.x, p.y, p.theta, noise, sigma)
    return Particles(x, y, t, p.log_w.copy())


# ---------------------------------------------------------------------------------------------
# Filter
# ---------------------------------------------------------------------------------------------


def landmark_motion() -> OdometryMotionParams:
    """Return the scenario's motion noise (alpha1..4 = 0.01, 0.001, 0.01, 0.001), no gate.

    With the gate at zero every step moves and resamples, as the seed's loop does.
    """
    return OdometryMotionParams(
        alpha1=0.01, alpha2=0.001, alpha3=0.01, alpha4=0.001, update_min_d_m=0.0,
        update_min_a_rad=0.0,
    )  # fmt: skip


def _no_agreement_map() -> AgreementMap:
    """Return a placeholder laser agreement map (the landmark filter overrides the agreement)."""
    return AgreementMap(np.zeros((1, 1)), np.zeros((1, 1), dtype=np.uint8), 1.0, 0.0, 0.0)


@dataclass(frozen=True)
class LandmarkConfig:
    """Every landmark-filter setting, with units; defaults match the simulated scenario.

    The defaults localize the scenario from a global start at every N from 200 up
    (benchmarks/bench_landmarks.py): adaptive tempering (ESS ratio 0.5) so the first, very
    peaked likelihoods cannot collapse the cloud onto one particle, and roughening so a
    small cloud keeps its diversity. ``plain()`` is the seed's algorithm without either.

    - ``n_particles``: N (fixed: KLD-sampling is off).
    - ``sensor``: the landmark likelihood; ``motion``: the odometry motion model's noise
      (alpha1..4, Thrun Table 5.6) and its motion gate, shared with the laser filter.
    - ``roughening``: jitter after resampling (Gordon 1993, K = 0.2).
    - ``resampler``: a name in mcl.resample.RESAMPLERS; ``resample_ess_fraction``: resample
      only when ESS < fraction N (None: after every move, as the seed does).
    - ``adaptive_tempering_ess_ratio``: the shared filter's adaptive tempering (Jasra et al.
      2011): one step may shrink the ESS by at most this factor (None: off, plain Bayes).
    - ``init_max_occupancy``: global initialization samples grid cells below this P(occupied).
    - ``estimator``: clustering of the pose estimate (mcl.estimate).
    - ``agreement_sigmas``: the health signal counts ranges within this many sigma_range_m.
    """

    n_particles: int = 2000
    sensor: LandmarkSensorParams = field(default_factory=LandmarkSensorParams)
    motion: OdometryMotionParams = field(default_factory=landmark_motion)
    roughening: RougheningParams = field(default_factory=lambda: RougheningParams(enabled=True))
    resampler: str = "systematic"
    resample_ess_fraction: float | None = None
    adaptive_tempering_ess_ratio: float | None = 0.5
    init_max_occupancy: float = 0.1
    estimator: EstimatorParams = field(default_factory=EstimatorParams)
    agreement_sigmas: float = 3.0

    def __post_init__(self) -> None:
        if self.n_particles < 1:
            raise ValueError(f"n_particles must be >= 1, got {self.n_particles}")
        r = self.adaptive_tempering_ess_ratio
        if r is not None and not 0.0 < r <= 1.0:
            raise ValueError(f"adaptive_tempering_ess_ratio must be in (0, 1] or None, got {r}")

    def plain(self) -> LandmarkConfig:
        """Return these settings as the seed's plain bootstrap filter: no tempering, roughening."""
        return dataclasses.replace(
            self, adaptive_tempering_ess_ratio=None,
            roughening=dataclasses.replace(self.roughening, enabled=False),
        )  # fmt: skip

    def filter_config(self) -> FilterConfig:
        """Return the shared filter's configuration: the plain bootstrap filter, this policy.

        No KLD-sampling, tempering only if asked for, and any other optional part of the shared
        filter that has an ``enabled`` switch (hypothesis keeping, random-particle injection)
        switched off, so that the landmark filter is the seed's algorithm plus roughening.
        """
        cfg = FilterConfig(
            n_particles=self.n_particles, resampler=self.resampler, resample_on_motion=True,
            resample_ess_fraction=self.resample_ess_fraction, resample_every_n=1,
            adaptive_tempering_ess_ratio=self.adaptive_tempering_ess_ratio,
            init_max_occupancy=self.init_max_occupancy,
            motion=self.motion, estimator=self.estimator, kld=KldParams(enabled=False),
        )  # fmt: skip
        off: dict[str, Any] = {}
        for f in dataclasses.fields(cfg):
            part = getattr(cfg, f.name)
            if dataclasses.is_dataclass(part) and getattr(part, "enabled", False) is True:
                off[f.name] = dataclasses.replace(part, enabled=False)  # type: ignore[type-var,misc]
        return dataclasses.replace(cfg, **off) if off else cfg


class LandmarkFilter(ParticleFilter):
    """ParticleFilter on landmark measurements, with optional roughening after resampling.

    ``update(control, scan)`` takes a LandmarkScan; the health signal ``scan_agreement`` is
    the share of measured ranges within ``agreement_sigmas`` sigma of the estimate's.
    """

    def __init__(
        self,
        config: LandmarkConfig,
        sensor: LandmarkModel,
        free: FreeSpace,
        rng: np.random.Generator,
        particles: Particles | None = None,
    ) -> None:
        super().__init__(
            config.filter_config(), sensor, free, _no_agreement_map(), np.zeros(0), 0.0, rng,
            particles,
        )  # fmt: skip
        self.landmark_config = config
        self.landmark_sensor = sensor

    def update(self, control: Control, scan: Scan) -> Estimate:
        """Run one step of the shared filter, then roughen the particles if it resampled."""
        est = super().update(control, scan)
        r = self.landmark_config.roughening
        h = self.last_health
        if r.enabled and h is not None and h.resampled:
            self.particles = roughen(self.particles, r, self.rng)
        return est

    def scan_agreement(self, pose: F64, scan: Scan) -> float:
        """Return the share of measured ranges within agreement_sigmas sigma of ``pose``'s."""
        if not isinstance(scan, LandmarkScan):
            raise TypeError("LandmarkFilter needs a LandmarkScan")
        n_sigma = self.landmark_config.agreement_sigmas
        return self.landmark_sensor.agreement(pose, scan, n_sigma)


@dataclass(frozen=True)
class LandmarkRunResult:
    """A landmark run: the shared per-step results plus the weighted means and the truth.

    ``run.scan_agreement`` is the landmark range agreement. ``mean_pose`` (S, 3) is the
    all-particle weighted mean (the seed's average); ``truth`` (S, 3) or None.
    """

    run: RunResult
    mean_pose: F64
    truth: F64 | None

    @property
    def position_error_m(self) -> F64 | None:
        """Return float64 (S,): distance from the estimate to the true position, or None."""
        if self.truth is None:
            return None
        out: F64 = np.hypot(
            self.run.pose[:, 0] - self.truth[:, 0], self.run.pose[:, 1] - self.truth[:, 1]
        )
        return out

    @property
    def heading_error_rad(self) -> F64 | None:
        """Return float64 (S,): |wrapped estimate heading - true heading|, or None."""
        if self.truth is None:
            return None
        d = (self.run.pose[:, 2] - self.truth[:, 2] + math.pi) % (2.0 * math.pi) - math.pi
        out: F64 = np.abs(d)
        return out


LandmarkStepCallback = Callable[[int, LandmarkFilter, Estimate], None]


def make_landmark_filter(
    lmap: LandmarkMap,
    config: LandmarkConfig,
    rng: np.random.Generator,
    *,
    initial_pose: F64 | None = None,
    initial_cov: F64 | None = None,
) -> LandmarkFilter:
    """Return a filter on ``lmap``: uniform over free space, or around ``initial_pose`` (3,)."""
    free = lmap.free_space(config.init_max_occupancy)
    sensor = LandmarkModel(config.sensor, lmap)
    if initial_pose is not None:
        cov = initial_cov if initial_cov is not None else np.diag([0.25, 0.25, 0.07])
        particles = init_gaussian(np.asarray(initial_pose, float), cov, config.n_particles, rng)
    else:
        particles = init_uniform_free(free, config.n_particles, rng)
    return LandmarkFilter(config, sensor, free, rng, particles)


def run_landmark_filter(
    seq: LandmarkSequence,
    lmap: LandmarkMap,
    config: LandmarkConfig,
    seed: int,
    *,
    initial_pose: F64 | None = None,
    initial_cov: F64 | None = None,
    on_step: LandmarkStepCallback | None = None,
) -> LandmarkRunResult:
    """Run the landmark filter over every step; the seed fully determines the result.

    Global initialization over the map's free space unless ``initial_pose`` (3,) is given.
    ``on_step(i, filter, estimate)`` is called after each step (recordings, progress).
    """
    rng = np.random.Generator(np.random.PCG64(seed))
    pf = make_landmark_filter(lmap, config, rng, initial_pose=initial_pose, initial_cov=initial_cov)
    s = len(seq)
    index = lmap.index_of(seq.ids)
    pose = np.zeros((s, 3))
    mean = np.zeros((s, 3))
    cov = np.zeros((s, 3, 3))
    flags = np.zeros((4, s), dtype=np.bool_)
    vals = np.zeros((6, s))
    n_part = np.zeros(s, dtype=np.int64)
    t_start = time.perf_counter()
    prev = seq.odom[0] if s else np.zeros(3)
    for i in range(s):
        t0 = time.perf_counter()
        a, b = int(seq.start[i]), int(seq.start[i + 1])
        scan = LandmarkScan.of(index[a:b], seq.range_m[a:b], seq.bearing_rad[a:b])
        est = pf.update(Control(prev, seq.odom[i]), scan)
        prev = seq.odom[i]
        h = pf.last_health
        assert h is not None
        pose[i] = est.pose
        mean[i] = est.mean_pose
        cov[i] = est.cov
        flags[:, i] = (est.converged, h.updated, h.resampled, h.zero_likelihood)
        n_part[i] = h.n_particles
        vals[:5, i] = (h.ess, h.spread_m, h.scan_agreement, h.odometry_jump_m, est.cluster_weight)
        vals[5, i] = (time.perf_counter() - t0) * 1e3
        if on_step is not None:
            on_step(i, pf, est)
    total = time.perf_counter() - t_start
    run = RunResult(
        t_ns=seq.t_ns.copy(), pose=pose, cov=cov, converged=flags[0], updated=flags[1],
        resampled=flags[2], zero_likelihood=flags[3], ess=vals[0], n_particles=n_part,
        spread_m=vals[1], scan_agreement=vals[2], odometry_jump_m=vals[3],
        cluster_weight=vals[4], compute_ms=vals[5], seed=int(seed), filter_seconds=total,
    )  # fmt: skip
    truth = None if seq.truth is None else seq.truth.copy()
    return LandmarkRunResult(run, mean, truth)


__all__ = [
    "LandmarkConfig",
    "LandmarkFilter",
    "LandmarkMap",
    "LandmarkModel",
    "LandmarkRunResult",
    "LandmarkScan",
    "LandmarkSensorParams",
    "LandmarkSequence",
    "RougheningParams",
    "landmark_loglik",
    "make_landmark_filter",
    "roughen",
    "roughening_sigma",
    "run_landmark_filter",
]
