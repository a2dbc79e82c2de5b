"""TUM trajectories: exact nanosecond stamps, errors naming the file and line."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from converters.errors import InputError
from pipeline.trajectory import read_tum_ns, write_tum


def test_tum_stamps_survive_to_the_nanosecond(tmp_path: Path) -> None:
    t_ns = 1_700_000_000_123_456_789 + np.arange(11, dtype=np.int64) * 1_000_000_000
    k = np.arange(11, dtype=np.float64)
    p = np.stack([10.0 + 0.5 * k, 20.5 + 0.0 * k, np.full(11, 0.25)], axis=1)
    write_tum(tmp_path / "t.tum", t_ns, p)
    got_t, got_p = read_tum_ns(tmp_path / "t.tum")
    assert got_t.tolist() == t_ns.tolist()
    np.testing.assert_allclose(got_p, p, atol=1e-8)
    (tmp_path / "bad.tum").write_text("# c\n1 2 3\n")
    with pytest.raises(InputError, match=r"bad\.tum:2: TUM line has 3 fields, expected 8"):
        read_tum_ns(tmp_path / "bad.tum")
