"""Relocalization on the real Wean logs after a kidnapping (truth-free).

Run from the repository root: ``.venv/bin/python benchmarks/bench_kidnap_real.py
[--config kidnap] [--seeds 0-2] [--cut-s 10]``.

Each of robotdata1..5 is cut with ``converters.kidnap.kidnap_log`` (the records of
``--cut-s`` seconds starting at 40% of the log removed, so the robot jumps), and the student's
hand-cut robotdata1 (``robotdata1_kidnapped_MiaoYu1``, cut at 65.9 s and 107.2 s) is run as
it is. Each is localized from global initialization through the normal path (``pipeline.run``,
no recording) and judged by ``mcl.evaluation.agreement.agreement_metrics``: relocalized when,
after the (last) cut, a scan's agreement and the median agreement over all later scans are
both >= 0.85; the time is seconds of log time after the cut. Every run is seeded: the numbers
depend on the machine only through the wall time.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "benchmarks"))
os.environ.setdefault("NUMBA_THREADING_LAYER", "workqueue")

from _common import footer, header, print_table  # noqa: E402

from converters.bundled import bundled_log_path  # noqa: E402
from converters.kidnap import kidnap_log  # noqa: E402
from mcl.evaluation.agreement import agreement_metrics  # noqa: E402
from pipeline.config import load_config  # noqa: E402
from pipeline.run import RunOptions, run  # noqa: E402
from pipeline.summary import (  # noqa: E402
    LOCALIZED_LAST_FRACTION,
    LOCALIZED_MAX_JUMP_M,
    LOCALIZED_MIN_AGREEMENT,
)

LOGS = ("robotdata1", "robotdata2", "robotdata3", "robotdata4", "robotdata5")
VARIANT = "robotdata1_kidnapped_MiaoYu1"
VARIANT_CUT_S = 107.2  # the later of its two cuts (65.854-66.875 s and 107.2-107.81 s)


def log_span_s(path: Path) -> tuple[float, float]:
    """Return the first and last timestamp (s) of a course log's records."""
    import gzip

    opener = gzip.open if path.suffix == ".gz" else open
    first = last = None
    with opener(path, "rt") as f:
        for line in f:
            parts = line.split()
            if not parts or parts[0] not in ("O", "L"):
                continue
            ts = float(parts[-1])
            first = ts if first is None else first
            last = ts
    assert first is not None and last is not None
    return first, last


def parse_seeds(text: str) -> list[int]:
    """Return the seeds of "A-B" or "A,B,C"."""
    if "-" in text:
        a, b = text.split("-")
        return list(range(int(a), int(b) + 1))
    return [int(s) for s in text.split(",")]


def main() -> None:
    """Cut, localize, judge; print one row per run and the totals."""
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--config", default=None, help="config file or preset (default: shipped)")
    ap.add_argument("--seeds", default="0-2", help="filter seeds, A-B or A,B")
    ap.add_argument("--cut-s", type=float, default=10.0, help="seconds removed at 40%% of a log")
    args = ap.parse_args()
    cfg = load_config(args.config)
    header("real Wean logs cut with mcl kidnap: relocalization (truth-free)")
    print(f"# config: {args.config or 'shipped defaults'}; cut {args.cut_s:g} s at 40% of each log")
    rows = []
    n_ok = n = 0
    with tempfile.TemporaryDirectory(prefix="bench-kidnap-") as tmp:
        cases: list[tuple[str, str, float]] = []
        for name in LOGS:
            src = bundled_log_path(name)
            t_first, t_last = log_span_s(src)
            t0 = t_first + 0.4 * (t_last - t_first)
            out = Path(tmp) / f"{name}-cut.log"
            kidnap_log(src, out, t0, t0 + args.cut_s)
            t1 = t0 + args.cut_s
            cases.append((f"{name} cut {t0:.1f}-{t1:.1f} s", str(out), t1))
        cases.append((f"{VARIANT} (hand cut)", VARIANT, VARIANT_CUT_S))
        for label, spec, cut_end_s in cases:
            for seed in parse_seeds(args.seeds):
                t = time.perf_counter()
                o = run(RunOptions(input=spec, record=False, config=cfg, seed=seed))
                wall = time.perf_counter() - t
                r = o.result
                m = agreement_metrics(
                    r.t_ns, r.scan_agreement, r.odometry_jump_m,
                    min_agreement=LOCALIZED_MIN_AGREEMENT, last_fraction=LOCALIZED_LAST_FRACTION,
                    max_jump_m=LOCALIZED_MAX_JUMP_M, kidnap_t_ns=round(cut_end_s * 1e9),
                )  # fmt: skip
                n += 1
                n_ok += bool(m.relocalized)
                rt = "-" if m.relocalization_time_s is None else f"{m.relocalization_time_s:.2f}"
                rows.append([
                    label, seed, "yes" if m.relocalized else "NO", rt,
                    f"{m.scan_agreement_median_last:.3f}", f"{wall:.1f}",
                ])  # fmt: skip
                print(f"# {label} seed {seed}: relocalized {m.relocalized}, {rt} s", flush=True)
    print_table(["log", "seed", "relocalized", "after s", "agreement last 80%", "wall s"], rows)
    print(f"relocalized: {n_ok}/{n}")
    footer()


if __name__ == "__main__":
    main()
