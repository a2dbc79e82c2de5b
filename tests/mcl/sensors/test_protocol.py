"""Every laser sensor model implements the one sensor protocol, both methods."""

from __future__ import annotations

import numpy as np
import pytest

from mcl.config import FilterConfig
from mcl.raycast.table import RangeTable
from mcl.sensors.protocol import SensorModel
from mcl.types import OccupancyGrid, Scan
from tests.mcl.conftest import ROOM_GEOMETRY, ROOM_LASER_OFFSET, ROOM_TRUE_POSE
from tests.mcl.sensors._room import exact_scan, particles_at, room_sensor


@pytest.mark.parametrize("model", ["beam", "likelihood_field"])
def test_models_implement_the_protocol(
    room: OccupancyGrid, room_table: RangeTable, model: str
) -> None:
    sensor: SensorModel = room_sensor(room, room_table, model, "table", 90)
    scan = Scan(exact_scan(room, ROOM_TRUE_POSE, ROOM_GEOMETRY), ROOM_LASER_OFFSET.copy())
    p = particles_at(np.vstack([ROOM_TRUE_POSE, ROOM_TRUE_POSE + 0.1]))
    tracked = sensor.log_likelihood(p, scan)
    assert tracked.shape == (2,) and tracked.dtype == np.float64
    assert sensor.log_likelihood(p, scan, converged=False).shape == (2,)
    cfg = FilterConfig()
    tempering = cfg.beam.tempering if model == "beam" else cfg.likelihood_field.tempering
    assert sensor.nats_per_measurement(scan) == pytest.approx(1.0 / (tempering * 90))
