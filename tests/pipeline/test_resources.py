"""Memory bounded up front: the estimate, the limit and its error naming the setting."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from mcl.config import FilterConfig
from mcl.types import OccupancyGrid, ScanSequence
from pipeline.resources import (
    LIMIT_ENV,
    ResourceError,
    check_memory,
    check_particle_memory,
    estimate_memory,
    memory_limit_bytes,
)


def _scans(range_max_m: float) -> ScanSequence:
    n = 2
    return ScanSequence(
        t_ns=np.arange(n, dtype=np.int64), odom=np.zeros((n, 3)), laser_offset=np.zeros((n, 3)),
        ranges_m=np.ones((n, 180), dtype=np.float32), angle_min_rad=-np.pi / 2,
        angle_increment_rad=np.pi / 180, range_max_m=range_max_m,
    )  # fmt: skip


def _grid() -> OccupancyGrid:
    occ = np.zeros((100, 50))
    return OccupancyGrid(occ, np.zeros_like(occ, dtype=bool), 0.1)


def test_estimate_grows_with_particles_and_table_size() -> None:
    cfg = FilterConfig()
    few = estimate_memory(dataclasses.replace(cfg, n_particles=1000), _grid(), _scans(80.0))
    many = estimate_memory(dataclasses.replace(cfg, n_particles=10**7), _grid(), _scans(80.0))
    assert many.particles > few.particles
    wide = estimate_memory(cfg, _grid(), _scans(600.0))
    assert wide.beam_tables > few.beam_tables * 50
    assert few.range_table == 2 * 5000 * 360 * 2


def test_limit_from_environment(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv(LIMIT_ENV, "2")
    assert memory_limit_bytes() == 2 * 1024**3
    monkeypatch.delenv(LIMIT_ENV)
    assert memory_limit_bytes() > 1024**3  # the machine's memory


@pytest.mark.parametrize("bad", ["x", "-1", "nan", "0"])
def test_bad_limit_is_an_input_error(monkeypatch: pytest.MonkeyPatch, bad: str) -> None:
    monkeypatch.setenv(LIMIT_ENV, bad)
    with pytest.raises(Exception, match=LIMIT_ENV):
        memory_limit_bytes()


def test_over_the_limit_names_the_setting(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv(LIMIT_ENV, "4")
    check_memory(FilterConfig(), _grid(), _scans(81.91))  # the default run fits
    with pytest.raises(ResourceError, match=r"1000000000 particles \(--particles"):
        check_memory(dataclasses.replace(FilterConfig(), n_particles=10**9))
    fine = dataclasses.replace(FilterConfig().beam, table_resolution_m=0.001)
    cfg = dataclasses.replace(FilterConfig(), beam=fine)
    with pytest.raises(ResourceError, match="beam model's tables"):
        check_memory(cfg, _grid(), _scans(600.0))


def test_particle_memory_alone(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv(LIMIT_ENV, "1")
    check_particle_memory(2000)
    with pytest.raises(ResourceError, match="10000000 particles"):
        check_particle_memory(10**7)


def test_the_coarse_table_estimate_is_its_one_cell_size_capped_by_the_budget() -> None:
    from mcl.raycast.coarse_table import coarse_table_nbytes

    cfg = dataclasses.replace(FilterConfig(), ray_caster="coarse")
    est = estimate_memory(cfg, _grid(), _scans(12.0))  # at most one row per cell, uint16
    assert est.range_table == coarse_table_nbytes(5000, 360, (100, 50), np.uint16, True)
    tight = estimate_memory(
        dataclasses.replace(cfg, ray_caster_memory_mb=0.5), _grid(), _scans(12.0)
    )
    assert tight.range_table == 500_000
