"""The beam density (Thrun Table 6.1), its table, and the fused range-table kernel."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from mcl.config import FilterConfig
from mcl.localize import prepare_map
from mcl.raycast.table import RangeTable
from mcl.sensors.beam import (
    BeamModelParams,
    BeamTable,
    _z_bin_of_cm,
    beam_loglik_range_table,
    beam_probability,
    build_beam_table,
)
from mcl.sensors.beam_model import BeamModel
from mcl.types import OccupancyGrid, Scan
from tests.mcl.conftest import (
    ROOM_GEOMETRY,
    ROOM_LASER_OFFSET,
    ROOM_RANGE_MAX_M,
    ROOM_TRUE_POSE,
)
from tests.mcl.sensors._room import exact_scan, particles_at, room_sensor

WEAN_MAX = 81.83  # robotdata1's range_max_m
TINY = 1e-12  # z_rand must be > 0: isolate one component with the others (almost) off


def phi(x: float) -> float:
    return 0.5 * (1.0 + math.erf(x / math.sqrt(2.0)))


def integrate(p_of_z, z_max: float, dz: float = 2e-4) -> float:  # type: ignore[no-untyped-def]
    """Midpoint rule over [0, z_max): the density has kinks and one jump (p_short at z*)."""
    z = (np.arange(round(z_max / dz)) + 0.5) * dz
    return float(np.sum(p_of_z(z)) * dz)


# Beam density ---------------------------------------------------------------------------------


@pytest.mark.parametrize("zstar", [0.05, 0.5, 3.0, 20.0, 60.0, WEAN_MAX - 0.1, WEAN_MAX, 100.0])
@pytest.mark.parametrize(
    "params",
    [BeamModelParams(), BeamModelParams(z_hit=0.5, z_short=0.3, z_max=0.1, z_rand=0.1,
                                        sigma_hit_m=0.05, lambda_short_per_m=1.5)],
    ids=["default", "sharp"],
)  # fmt: skip
def test_beam_probability_integrates_to_one(zstar: float, params: BeamModelParams) -> None:
    """Integral over [0, z_max) plus the max-range point mass (weight z_max) is 1."""
    total = integrate(lambda z: beam_probability(z, zstar, params, WEAN_MAX), WEAN_MAX)
    assert total + params.weights()[2] == pytest.approx(1.0, abs=2e-3)


@pytest.mark.parametrize("zstar", [0.0, 0.1, 2.0, WEAN_MAX - 0.2, WEAN_MAX])
def test_truncated_gaussian_normalization(zstar: float) -> None:
    p = BeamModelParams(z_hit=1.0, z_short=0.0, z_max=0.0, z_rand=TINY, sigma_hit_m=0.2)
    s = p.sigma_hit_m
    mass = phi((WEAN_MAX - zstar) / s) - phi(-zstar / s)
    z = np.array([0.0, zstar, zstar + 0.1, zstar - 0.15, WEAN_MAX - 1e-6])
    z = z[(z >= 0) & (z < WEAN_MAX)]
    want = np.exp(-0.5 * ((z - zstar) / s) ** 2) / (s * math.sqrt(2 * math.pi)) / mass
    np.testing.assert_allclose(beam_probability(z, zstar, p, WEAN_MAX), want, rtol=1e-9, atol=1e-10)
    assert integrate(lambda v: beam_probability(v, zstar, p, WEAN_MAX), WEAN_MAX) == pytest.approx(
        1.0, abs=1e-3
    )
    # Outside [0, z_max] the hit part vanishes.
    assert beam_probability(np.array([-0.01]), zstar, p, WEAN_MAX)[0] == 0.0


@pytest.mark.parametrize("zstar", [0.3, 4.0, 50.0])
def test_p_short_is_zero_beyond_zstar(zstar: float) -> None:
    p = BeamModelParams(z_hit=0.0, z_short=1.0, z_max=0.0, z_rand=TINY, lambda_short_per_m=0.5)
    lam = p.lambda_short_per_m
    below = np.linspace(0.0, zstar, 50)
    want = lam * np.exp(-lam * below) / (1.0 - math.exp(-lam * zstar))
    np.testing.assert_allclose(
        beam_probability(below, zstar, p, WEAN_MAX), want, rtol=1e-9, atol=1e-12
    )
    above = np.linspace(zstar + 1e-6, WEAN_MAX, 50)
    assert np.all(beam_probability(above, zstar, p, WEAN_MAX) < 1e-12)


def test_max_and_rand_components() -> None:
    pm = BeamModelParams(z_hit=0.0, z_short=0.0, z_max=1.0, z_rand=TINY)
    got = beam_probability(np.array([0.0, 10.0, WEAN_MAX, WEAN_MAX + 5]), 10.0, pm, WEAN_MAX)
    np.testing.assert_allclose(got, [0.0, 0.0, 1.0, 1.0], atol=1e-12)
    pr = BeamModelParams(z_hit=0.0, z_short=0.0, z_max=0.0, z_rand=1.0)
    got = beam_probability(np.array([0.0, 10.0, WEAN_MAX - 1e-3, WEAN_MAX]), 10.0, pr, WEAN_MAX)
    np.testing.assert_allclose(got, [1 / WEAN_MAX] * 3 + [0.0])


def test_params_validation() -> None:
    with pytest.raises(ValueError):
        BeamModelParams(z_rand=0.0)
    with pytest.raises(ValueError):
        BeamModelParams(z_hit=-0.1)
    with pytest.raises(ValueError):
        BeamModelParams(n_beams_used=-1)
    assert sum(BeamModelParams(1, 1, 1, 1).weights()) == pytest.approx(1.0)
    assert BeamModelParams(n_beams_used=0).n_beams_used == 0  # all beams


def test_an_invalid_reading_has_no_z_bin() -> None:
    table = build_beam_table(BeamModelParams(), 10.0)
    with pytest.raises(ValueError, match="NaN"):
        table.z_bins(np.array([1.0, np.nan]))


# Beam table -----------------------------------------------------------------------------------

TABLE_MAX = ROOM_RANGE_MAX_M


TABLE_PARAMS = [
    dataclasses.replace(BeamModelParams(), table_resolution_m=0.02),
    BeamModelParams(),  # whatever the default resolution is
    dataclasses.replace(BeamModelParams(), sigma_hit_m=0.1, table_resolution_m=0.01),
]


@pytest.fixture(scope="module", params=TABLE_PARAMS, ids=["q0.02", "default", "sharp-q0.01"])
def params_table(request: pytest.FixtureRequest) -> tuple[BeamModelParams, BeamTable]:
    params: BeamModelParams = request.param
    return params, build_beam_table(params, TABLE_MAX)


def test_beam_table_layout_and_bins(params_table: tuple[BeamModelParams, BeamTable]) -> None:
    params, table = params_table
    q = table.resolution_m
    n = table.n_bins
    assert q == params.table_resolution_m and table.range_max_m == TABLE_MAX
    assert n == math.floor(TABLE_MAX / q + 0.5) + 2  # regular bins 0..z_max, + max bin
    assert table.log_p.shape == (n, n) and table.log_p.dtype == np.float32
    assert np.isfinite(table.log_p).all()
    r = np.array([0.0, 0.49 * q, 0.51 * q, 1.0, 3.333, TABLE_MAX - 1e-4, TABLE_MAX, TABLE_MAX + 2])
    b = table.z_bins(r)
    assert b.dtype == np.int32
    want = [0, 0, 1, round(1.0 / q), math.floor(3.333 / q + 0.5), n - 2, n - 1, n - 1]
    np.testing.assert_array_equal(b, want)
    if q == 0.02:  # by hand
        np.testing.assert_array_equal(b[:5], [0, 0, 1, 50, 167])
    # float32 readings at exactly the float32 range_max also land in the max bin
    r32 = np.float32(7.83)  # not representable: float32(7.83) != 7.83
    t32 = build_beam_table(params, float(r32))
    got = t32.z_bins(np.array([r32], dtype=np.float32))
    assert got[0] == t32.n_bins - 1


@pytest.mark.parametrize("range_max_m", [0.0, -1.0, 656.0, 1e6, math.inf, math.nan])
def test_the_beam_table_is_sized_by_the_declared_maximum_only(range_max_m: float) -> None:
    """No table from a range beyond the sensor's limit (a single reading never sizes it)."""
    with pytest.raises(ValueError, match="range_max_m must be in"):
        build_beam_table(BeamModelParams(), range_max_m)


def test_beam_table_equals_the_formula_at_bin_centres(
    params_table: tuple[BeamModelParams, BeamTable],
) -> None:
    params, table = params_table
    q, n = table.resolution_m, table.n_bins
    rng = np.random.default_rng(0)
    kz = rng.integers(0, n - 1, 500)
    kzs = rng.integers(0, n - 1, 500)
    z = np.minimum(kz * q, TABLE_MAX - 1e-9)
    zs = np.minimum(kzs * q, TABLE_MAX)
    want = np.log(beam_probability(z, zs, params, TABLE_MAX)).astype(np.float32)
    np.testing.assert_allclose(table.log_p[kz, kzs], want, rtol=1e-6)
    # The last row is the max-range reading: z_max point mass (+ densities evaluated at z_max).
    last = np.log(
        beam_probability(np.full(n - 1, TABLE_MAX), np.arange(n - 1) * q, params, TABLE_MAX)
    )
    np.testing.assert_allclose(table.log_p[n - 1, : n - 1], last.astype(np.float32), rtol=1e-6)


def test_tabulated_matches_direct_within_table_resolution(
    params_table: tuple[BeamModelParams, BeamTable],
) -> None:
    """At random (z, z*), the table's value is log p over its bin cell (a +-q/2 box)."""
    params, table = params_table
    q, n = table.resolution_m, table.n_bins
    rng = np.random.default_rng(1)
    m = 400
    zs = rng.uniform(0.0, TABLE_MAX, m)
    z = np.clip(zs + rng.normal(0.0, 0.5, m), 0.0, TABLE_MAX - 1e-6)  # concentrate near z*
    kz = table.z_bins(z)
    kzs = np.minimum(np.floor(zs / q + 0.5).astype(np.int64), n - 2)  # as the kernels bin z*
    got = table.log_p[kz, kzs].astype(np.float64)
    direct = np.log(beam_probability(z, zs, params, TABLE_MAX))
    # Range of log p over each (z, z*) cell, from a 9 x 9 sub-grid.
    off = np.linspace(-q / 2, q / 2, 9)
    cz = np.clip(kz[:, None, None] * q + off[None, :, None], 0.0, TABLE_MAX - 1e-9)
    czs = np.clip(kzs[:, None, None] * q + off[None, None, :], 0.0, TABLE_MAX)
    sub = np.log(beam_probability(cz, czs, params, TABLE_MAX))
    lo, hi = sub.min(axis=(1, 2)), sub.max(axis=(1, 2))
    slack = 1e-4 + 0.1 * (hi - lo)
    assert np.all(got >= lo - slack) and np.all(got <= hi + slack)
    assert np.all(np.abs(got - direct) <= (hi - lo) + slack)
    # Typical error: half a bin in z and in z* times the hit Gaussian's log slope near z*.
    assert float(np.median(np.abs(got - direct))) < q / params.sigma_hit_m


# The fast kernels against plain references ---------------------------------------------------


@pytest.mark.parametrize("q", [0.04, 0.05, 0.013])
def test_cm_to_z_bin_lookup_is_the_direct_conversion(q: float) -> None:
    """_z_bin_of_cm[min(c, L)] == min(int(uint16 c * float32(1 / q cm) + 0.5), max bin), all c."""
    inv = np.float32(1.0 / (q * 100.0))
    max_bin = int(math.floor(WEAN_MAX / q + 0.5))
    lut = _z_bin_of_cm(inv, max_bin)
    c = np.arange(65536)
    direct = np.minimum(((c.astype(np.float32) * inv).astype(np.float64) + 0.5).astype(np.int64),
                        max_bin)  # fmt: skip
    assert lut[-1] == max_bin and (len(lut) == 65536 or lut[-2] < max_bin)
    np.testing.assert_array_equal(lut[np.minimum(c, len(lut) - 1)], direct)


def _fused_reference(  # type: ignore[no-untyped-def]
    x, y, theta, offset, geometry, beam_idx, z_bins, table, log_p, q, off_map, admissible
) -> np.ndarray:
    """The fused beam kernel's documented computation, one particle and beam at a time."""
    n_angles, res = table.n_angles, table.resolution_m
    nx, ny = table.cell_index.shape
    per_rad = n_angles / (2.0 * math.pi)
    inv = np.float32(1.0 / (q * 100.0))
    max_bin = log_p.shape[1] - 2
    bb = [(int(b) * geometry.angle_increment_rad * per_rad) % n_angles for b in beam_idx]
    out = np.empty(len(x))
    for i in range(len(x)):
        ox, oy = table.origin_x_m, table.origin_y_m
        rx, ry = math.floor((x[i] - ox) / res), math.floor((y[i] - oy) / res)
        c, s = math.cos(theta[i]), math.sin(theta[i])
        lx = x[i] + c * offset[0] - s * offset[1]
        ly = y[i] + s * offset[0] + c * offset[1]
        ix, iy = math.floor((lx - ox) / res), math.floor((ly - oy) / res)
        ok = 0 <= rx < nx and 0 <= ry < ny and admissible[rx, ry] and 0 <= ix < nx and 0 <= iy < ny
        row = int(table.cell_index[ix, iy]) if ok else -1
        if row < 0:
            out[i] = off_map * len(beam_idx)
            continue
        a0 = (theta[i] + offset[2] + geometry.angle_min_rad) * per_rad
        a0 -= math.floor(a0 / n_angles) * n_angles
        acc = np.float32(0.0)
        for j in range(len(beam_idx)):
            a = int(a0 + bb[j] + 0.5) % n_angles
            zb = min(int(float(np.float32(table.ranges_cm[row, a]) * inv) + 0.5), max_bin)
            acc = np.float32(acc + log_p[z_bins[j], zb])
        out[i] = float(acc)
    return out


@pytest.mark.parametrize("n_beams_used", [0, 60])
def test_fused_beam_kernel_equals_its_reference(
    room: OccupancyGrid, room_table: RangeTable, n_beams_used: int
) -> None:
    """beam_loglik_range_table (two passes, prefetch, lookups) == the plain loop, bit for bit."""
    cfg = FilterConfig(beam=dataclasses.replace(BeamModelParams(), n_beams_used=n_beams_used))
    pm = prepare_map(room, cfg, room_table)
    model = BeamModel(cfg.beam, ROOM_GEOMETRY, pm.admissible, range_table=room_table)
    rng = np.random.default_rng(5)
    n = 300  # several parallel tasks; includes off-map and in-wall particles
    x = rng.uniform(-0.3, 6.3, n)
    y = rng.uniform(-0.3, 4.3, n)
    theta = rng.uniform(-9.0, 9.0, n)
    z = exact_scan(room, ROOM_TRUE_POSE, ROOM_GEOMETRY)
    z_bins = model.table.z_bins(z[model.beam_idx])
    t = room_table
    off = ROOM_LASER_OFFSET.copy()
    got = beam_loglik_range_table(
        x, y, theta, off, ROOM_GEOMETRY.angle_min_rad, ROOM_GEOMETRY.angle_increment_rad,
        model.beam_idx, z_bins, t.cell_index, t.ranges_cm, t.n_angles, t.resolution_m,
        t.origin_x_m, t.origin_y_m, model.table.log_p, model.table.resolution_m,
        model.off_map_log_p, pm.admissible.mask,
    )  # fmt: skip
    want = _fused_reference(
        x, y, theta, off, ROOM_GEOMETRY, model.beam_idx, z_bins, t, model.table.log_p,
        model.table.resolution_m, model.off_map_log_p, pm.admissible.mask,
    )  # fmt: skip
    assert (want != model.off_map_log_p * len(model.beam_idx)).sum() > n // 3
    np.testing.assert_array_equal(got, want)


def test_fused_kernel_does_not_depend_on_the_thread_count(
    room: OccupancyGrid, room_table: RangeTable
) -> None:
    """The fused beam kernel: same bytes on 1 thread as on all of them."""
    import numba

    if numba.config.NUMBA_NUM_THREADS < 2:
        pytest.skip("needs 2 Numba threads")
    rng = np.random.default_rng(8)
    n = 1000
    p = particles_at(np.stack([rng.uniform(0, 6, n), rng.uniform(0, 4, n),
                               rng.uniform(-4, 4, n)], 1))  # fmt: skip
    scan = Scan(exact_scan(room, ROOM_TRUE_POSE, ROOM_GEOMETRY), ROOM_LASER_OFFSET.copy())
    beam = room_sensor(room, room_table, "beam", "table", 0)
    before = numba.get_num_threads()
    try:
        numba.set_num_threads(1)
        one = beam.log_likelihood(p, scan)
        numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)
        many = beam.log_likelihood(p, scan)
    finally:
        numba.set_num_threads(before)
    assert one.tobytes() == many.tobytes()
