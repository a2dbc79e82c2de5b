"""Growing paths broken at jumps."""

from __future__ import annotations

import numpy as np

from recordings import strips


def test_paths_grow_and_break_at_jumps() -> None:
    xy = np.stack([np.arange(10.0), np.zeros(10)], axis=1)
    xy[5:, 1] = 20.0  # the path jumps between poses 4 and 5
    breaks = strips.jump_breaks(np.where(np.arange(10) == 5, 20.0, 0.0), 0.5)
    rows, found, counts = strips.growing_strips(xy, 0, 10, breaks)
    assert rows.tolist() == list(range(10))
    assert counts.tolist() == [0, 1, 1, 1, 1, 1, 2, 2, 2, 2]  # one-pose pieces are not drawn
    last = found[-2:]
    np.testing.assert_array_equal(last[0][:, 0], np.arange(5.0))
    np.testing.assert_array_equal(last[1][:, 0], np.arange(5.0, 10.0))
    assert all(s.dtype == np.float32 for s in found)


def test_long_paths_are_decimated_and_end_at_the_last_pose() -> None:
    n = 3 * strips.MAX_ROWS
    xy = np.stack([np.arange(n, dtype=float), np.zeros(n)], axis=1)
    rows, found, counts = strips.growing_strips(xy, 0, n, np.zeros(n, dtype=bool))
    assert rows.size <= strips.MAX_ROWS + 1 and rows[-1] == n - 1
    assert counts.sum() == len(found)
    assert found[-1][-1, 0] == n - 1 and found[-1].shape[0] <= strips.MAX_POINTS + 1
