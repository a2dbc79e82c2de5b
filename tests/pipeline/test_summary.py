"""The truth-free verdict of a run and its one-line summary."""

from __future__ import annotations

import math

import numpy as np

from mcl.run import RunResult
from pipeline import summary as ps


def fake_result(
    agreement: list[float], converged: list[bool], jumps: list[float] | None = None
) -> RunResult:
    s = len(agreement)
    z = np.zeros(s)
    j = np.zeros(s) if jumps is None else np.array(jumps, dtype=np.float64)
    f = np.zeros(s, dtype=bool)
    return RunResult(
        t_ns=np.arange(s, dtype=np.int64), pose=np.zeros((s, 3)), cov=np.zeros((s, 3, 3)),
        converged=np.array(converged), updated=f, resampled=f, zero_likelihood=f, ess=z,
        n_particles=np.zeros(s, dtype=np.int64), spread_m=z, scan_agreement=np.array(agreement),
        odometry_jump_m=j, cluster_weight=z, compute_ms=z, seed=0, filter_seconds=0.0,
    )  # fmt: skip


def test_localization_verdict() -> None:
    good = [0.0, 0.1] + [0.9] * 8  # the first 20% do not count
    v = ps.localization_verdict(fake_result(good, [False] + [True] * 9))
    assert v["localized"] and v["converged"] and v["scan_agreement_median_last80"] == 0.9
    v = ps.localization_verdict(fake_result(good, [True] * 9 + [False]))
    assert not v["localized"] and not v["converged"]
    low = [0.9] * 2 + [0.8] * 5 + [0.95] * 3
    assert not ps.localization_verdict(fake_result(low, [True] * 10))["localized"]
    nan = [math.nan] * 2 + [0.9] * 4 + [math.nan] * 4
    assert ps.localization_verdict(fake_result(nan, [True] * 10))["localized"]


def test_localization_verdict_counts_jumps_over_the_judged_stretch() -> None:
    """Jumps count over the last 80% (or from an earlier final convergence), not only after
    the final convergence: flipping between basins until the last scans is not localized."""
    n = 20
    start = math.floor((1.0 - ps.LOCALIZED_LAST_FRACTION) * n)  # the tail's first scan
    good = [0.9] * n
    late = [False] * (n - 2) + [True] * 2  # converged only over the last two scans
    jump_mid = [0.0] * n
    jump_mid[n // 2] = 3.0
    v = ps.localization_verdict(fake_result(good, late, jump_mid))
    assert not v["localized"] and v["n_jumps"] == 1 and v["max_jump_m"] == 3.0
    assert v["jumps_judged_from_index"] == start
    # A jump in the first 20% while still searching does not count...
    early = [0.0] * n
    early[start - 1] = 4.0
    searching = [False] * start + [True] * (n - start)
    v = ps.localization_verdict(fake_result(good, searching, early))
    assert v["localized"] and v["n_jumps"] == 0
    # ...but one after an earlier final convergence does.
    v = ps.localization_verdict(fake_result(good, [True] * n, early))
    assert not v["localized"] and v["jumps_judged_from_index"] == 1 and v["n_jumps"] == 1
    # Jumps up to 0.5 m are odometry noise, not a lost estimate.
    small = [0.0] * n
    small[n // 2] = 0.5
    assert ps.localization_verdict(fake_result(good, [True] * n, small))["localized"]


def _summary(outputs: dict[str, str]) -> dict[str, object]:
    return {
        "log": "small", "n_scans": 10, "n_particles": 100, "n_particles_min": 100,
        "n_particles_max": 100, "converged_index": 2, "converged_t_s": 0.5,
        "scan_agreement_mean": 0.9, "localized": True, "outputs": outputs,
        "seconds": {"wall": 3.0, "filter_setup": 0.5, "filter": 1.0, "recording": 0.2,
                    "step_hooks": 0.05},
    }  # fmt: skip


def test_summary_line_names_what_was_written() -> None:
    line = ps.summary_line(_summary({"recording": "r.rrd", "trajectory": "r.tum"}))
    assert "recording 0.2 s" in line and line.endswith("-> recording r.rrd, trajectory r.tum")
    line = ps.summary_line(_summary({"trajectory": "r.tum"}))  # --no-recording
    assert "recording" not in line and line.endswith("-> trajectory r.tum")
    assert ps.summary_line(_summary({})).endswith("(filter 1.5 s); wrote nothing")


def test_verdict_text_states_every_criterion() -> None:
    text = ps.verdict_criteria_text()
    assert "converged" in text and ">= 0.85" in text and "80%" in text and "0.5 m" in text
