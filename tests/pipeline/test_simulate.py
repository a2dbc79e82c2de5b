"""The driven length of a simulated log, from its truth path."""

from __future__ import annotations

from types import SimpleNamespace
from typing import Any

import numpy as np

from pipeline.simulate import SimulateOutcome, driven_length_m


def test_driven_length_is_the_truth_path_without_the_teleport() -> None:
    pose = np.array([[0.0, 0, 0], [1, 0, 0], [2, 0, 0], [20, 5, 0], [20, 6, 0]])
    t = np.arange(5, dtype=np.int64) * 100
    sim: Any = SimpleNamespace(truth_pose=pose, scan_t_ns=t, kidnap_t_ns=None)
    assert driven_length_m(sim) == float(2 + np.hypot(18, 5) + 1)
    sim.kidnap_t_ns = 250  # the robot is at the new pose from scan 3 on
    assert driven_length_m(sim) == 3.0


def test_summary_line() -> None:
    from pathlib import Path

    out = SimulateOutcome(Path("s.log"), Path("s.tum"), 60.0, 400, 900, 10.4, None, 30.0, 12.5)
    line = out.line()
    assert "drove 10.4 m" in line and "route" not in line and "kidnapped at 30.00 s" in line
