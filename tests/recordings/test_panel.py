"""The "Run" panel and the verdict's moments."""

from __future__ import annotations

from types import SimpleNamespace
from typing import Any

import numpy as np

from recordings.panel import JUMP_M, moments, run_panel


def fake_result(converged_from: int, jumps: dict[int, float], switched: list[int]) -> Any:
    s = 50
    conv = np.arange(s) >= converged_from if converged_from >= 0 else np.zeros(s, dtype=bool)
    jump = np.zeros(s)
    for i, v in jumps.items():
        jump[i] = v
    sw = np.zeros(s, dtype=bool)
    sw[switched] = True
    return SimpleNamespace(
        t_ns=np.arange(s, dtype=np.int64) * 200_000_000 + 5, converged=conv,
        converged_index=converged_from, odometry_jump_m=jump,
        recovery=SimpleNamespace(switched=sw),
    )  # fmt: skip


def test_moments_are_convergence_jumps_after_it_and_take_overs() -> None:
    r = fake_result(10, {3: 5.0, 20: JUMP_M + 0.1, 30: JUMP_M - 0.1}, [40])
    found = moments(r)
    got = [(m.index, m.kind) for m in found]
    assert got == [(10, "converged"), (20, "jump"), (40, "take-over")]
    assert "t = 2.0 s" in found[0].text
    never = moments(fake_result(-1, {}, []))
    assert never == []


def test_panel_has_the_verdict_line_and_results_beside_settings() -> None:
    r = fake_result(10, {20: 2.0}, [])
    results = {"scans": 50, "localized": False, "mean scan agreement": 0.91234,
               "ray caster": "table", "augmented MCL: scans with a challenger": 3}  # fmt: skip
    text = run_panel("log", "/a/b/log.mcap", 4, results, {"resampler": "systematic"}, moments(r))
    lines = text.splitlines()
    assert lines[0] == "**log** · seed 4 · 50 scans · `log.mcap`"
    assert "**NOT LOCALIZED**" in lines[2] and "1 jumps" in lines[2] and "2.0 s" in lines[2]
    table = [ln for ln in lines if ln.startswith("| ")][1:]
    assert table[0] == "| mean scan agreement | 0.912 | resampler | systematic |"
    assert "| ray caster | table |" in text  # the caster is a setting
    assert "scans with challenger" in text and "augmented MCL:" not in text
    assert len(table) <= 8  # readable without scrolling
