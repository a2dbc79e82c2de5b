"""Command-line fuzz of ``mcl``: hostile inputs through the real CLI, outcomes counted by kind.

Every case runs ``mcl`` (``pipeline.cli.app``) in a child process forked from a warmed-up
parent (the Numba kernels are compiled once), with a wall-clock limit; the child's peak
resident memory comes from ``wait4``. A case's outcome is one of:

- ``ok``: exit 0; ``error``: exit 1 with exactly one ``error: ...`` line on stderr;
  ``usage``: exit 2 (click's usage errors);
- ``traceback`` (a Python traceback on stderr), ``internal`` (the guard's "internal error"
  line: a defect), ``hang`` (over ``--timeout`` s), ``memory`` (peak RSS over ``--memory-gb``),
  ``leftover`` (a temporary file or folder of the run remains), ``other`` (anything else:
  several stderr lines, a signal, an undocumented exit status).

Modes: ``--listed`` runs the named hostile cases (course log, MCAP, ROS map, config, outputs,
signals) and prints a table of each case's outcome and first stderr line; the mutation fuzz
(``--course-log N --mcap N --ros-map N``) mutates a 39-scan slice of robotdata1, its MCAP and
a ROS map of Wean, seeded (``--seed``), and prints counts by outcome per reader.

    .venv/bin/python benchmarks/fuzz_cli.py --listed
    .venv/bin/python benchmarks/fuzz_cli.py --course-log 1000 --mcap 200 --ros-map 200
"""

from __future__ import annotations

import argparse
import collections
import json
import os
import shutil
import signal
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
if str(REPO) not in sys.path:
    sys.path.insert(0, str(REPO))

os.environ.setdefault("NUMBA_THREADING_LAYER", "workqueue")

from benchmarks._fuzz_cases import (  # noqa: E402
    FUZZ_ARGS,
    Case,
    fuzz_cases,
    listed_cases,
    signal_cases,
)
from benchmarks._fuzz_inputs import Inputs  # noqa: E402

BAD_OUTCOMES = ("traceback", "internal", "hang", "memory", "leftover", "other")


@dataclass
class Outcome:
    """What one case did."""

    kind: str
    rc: int
    seconds: float
    peak_mb: float
    first_line: str = ""
    detail: str = ""


# ---------------------------------------------------------------------------------------------
# Running one case
# ---------------------------------------------------------------------------------------------


def _child(args: list[str], workdir: Path, tmpdir: Path, env: dict[str, str]) -> None:
    """Run ``mcl args`` in this (forked) process and exit with its status."""
    os.chdir(workdir)
    out = os.open(workdir / ".stdout", os.O_WRONLY | os.O_CREAT | os.O_TRUNC)
    err = os.open(workdir / ".stderr", os.O_WRONLY | os.O_CREAT | os.O_TRUNC)
    os.dup2(out, 1)
    os.dup2(err, 2)
    os.environ.update(env)
    os.environ["TMPDIR"] = str(tmpdir)
    tempfile.tempdir = str(tmpdir)
    signal.signal(signal.SIGINT, signal.default_int_handler)
    code = 0
    try:
        from pipeline.cli import app

        app(args, prog_name="mcl", standalone_mode=True)
    except SystemExit as exc:
        code = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
    except BaseException:  # what would reach the user's terminal as a traceback
        import traceback

        traceback.print_exc()
        code = 1
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)


def _leftovers(workdir: Path, tmpdir: Path, before: set[str]) -> list[str]:
    """Return temporaries of the run left in its folder or its TMPDIR (tracebacks excepted)."""
    left = [p.name for p in tmpdir.iterdir() if not p.name.startswith("mcl-traceback-")]
    for p in workdir.rglob("*"):
        rel = str(p.relative_to(workdir))
        if rel in before or p.name in (".stdout", ".stderr"):
            continue
        if ".tmp" in p.name or p.name.startswith(".tmp-batch"):
            left.append(rel)
    return left


def classify(rc: int, stderr: str, timed_out: bool, peak_mb: float, memory_mb: float) -> str:
    """Return the outcome kind of a finished case."""
    lines = [ln for ln in stderr.splitlines() if ln.strip()]
    if timed_out:
        return "hang"
    if "Traceback (most recent call last)" in stderr:
        return "traceback"
    if any("internal error" in ln for ln in lines):
        return "internal"
    if peak_mb > memory_mb:
        return "memory"
    if rc == 0:
        return "ok"
    if rc == 1 and len(lines) == 1 and lines[0].startswith("error: "):
        return "error"
    if rc == 2:
        return "usage"
    return "other"


def run_case(case: Case, root: Path, timeout_s: float, memory_mb: float) -> Outcome:
    """Set up ``case`` in a fresh folder under ``root``, run it in a forked child, classify it."""
    workdir = root / case.name
    shutil.rmtree(workdir, ignore_errors=True)
    workdir.mkdir(parents=True)
    tmpdir = root / f"{case.name}.tmpdir"
    shutil.rmtree(tmpdir, ignore_errors=True)
    tmpdir.mkdir()
    case.setup(workdir)
    before = {str(p.relative_to(workdir)) for p in workdir.rglob("*")}
    start = time.perf_counter()
    pid = os.fork()
    if pid == 0:  # pragma: no cover - the child
        _child(case.args, workdir, tmpdir, case.env)
    timed_out = False
    while True:
        done, status, usage = os.wait4(pid, os.WNOHANG)
        if done:
            break
        if time.perf_counter() - start > timeout_s:
            os.kill(pid, signal.SIGKILL)
            _, status, usage = os.wait4(pid, 0)
            timed_out = True
            break
        time.sleep(0.02)
    seconds = time.perf_counter() - start
    rc = os.waitstatus_to_exitcode(status)
    stderr = (workdir / ".stderr").read_text(errors="replace")
    peak_mb = usage.ru_maxrss / 1024.0
    kind = classify(rc, stderr, timed_out, peak_mb, memory_mb)
    left = _leftovers(workdir, tmpdir, before)
    if left and kind in ("ok", "error", "usage"):
        kind = "leftover"
    lines = [ln for ln in stderr.splitlines() if ln.strip()]
    first = lines[0] if lines else (workdir / ".stdout").read_text(errors="replace").strip()
    detail = (stderr[-2000:] if kind in BAD_OUTCOMES else "") + (f" left: {left}" if left else "")
    shutil.rmtree(workdir, ignore_errors=True)
    shutil.rmtree(tmpdir, ignore_errors=True)
    return Outcome(kind, rc, seconds, peak_mb, first[:200], detail)


# ---------------------------------------------------------------------------------------------


def main() -> None:
    """Run the listed cases or the mutation fuzz; print the table or the counts."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--listed", action="store_true", help="Run the named hostile cases.")
    ap.add_argument("--signals", action="store_true", help="SIGINT / SIGTERM to real commands.")
    ap.add_argument("--course-log", type=int, default=0, help="Mutation cases of the course log.")
    ap.add_argument("--mcap", type=int, default=0, help="Mutation cases of the MCAP.")
    ap.add_argument("--ros-map", type=int, default=0, help="Mutation cases of the ROS map.")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--timeout", type=float, default=60.0, help="Seconds before a case is a hang.")
    ap.add_argument("--memory-gb", type=float, default=4.0, help="Peak RSS above which: memory.")
    ap.add_argument("--json", type=Path, default=None, help="Write every outcome here.")
    args = ap.parse_args()
    root = Path(tempfile.mkdtemp(prefix="mcl-fuzz-"))
    os.environ["MCL_CACHE_DIR"] = str(root / "cache")
    try:
        inputs = Inputs(root)
        warm = Case("warm-up", "-", ["run", str(inputs.log_path), *FUZZ_ARGS], expect="ok")
        from pipeline.cli import app

        try:  # compile and load every kernel once in the parent; children inherit them
            app(warm.args, prog_name="mcl", standalone_mode=True)
        except SystemExit:
            pass
        memory_mb = args.memory_gb * 1024
        results: list[dict[str, object]] = []
        if args.listed:
            print("| case | reader | expected | outcome | exit | s | peak MB | stderr / stdout |")
            print("| --- | --- | --- | --- | --- | --- | --- | --- |")
            for case in listed_cases(inputs):
                o = run_case(case, root / "cases", args.timeout, memory_mb)
                good = o.kind == case.expect
                mark = "" if good else " (UNEXPECTED)"
                print(
                    f"| {case.name} | {case.group} | {case.expect} | {o.kind}{mark} | {o.rc} | "
                    f"{o.seconds:.1f} | {o.peak_mb:.0f} | {o.first_line.replace('|', '/')} |",
                    flush=True,
                )
                if o.detail:
                    print(f"  detail: {o.detail[-600:]!r}", file=sys.stderr)
                results.append(
                    {"case": case.name, "group": case.group, "expect": case.expect, **o.__dict__}
                )
        if args.signals:
            print("| case | signal | expected | outcome | detail |")
            print("| --- | --- | --- | --- | --- |")
            for name, kind, detail in signal_cases(inputs, root / "signals"):
                print(f"| {name} | signal | interrupted (130) | {kind} | {detail} |", flush=True)
        cases = fuzz_cases(inputs, args.course_log, args.mcap, args.ros_map, args.seed)
        counts: dict[str, collections.Counter[str]] = collections.defaultdict(collections.Counter)
        worst: dict[str, float] = collections.defaultdict(float)
        peak: dict[str, float] = collections.defaultdict(float)
        start = time.perf_counter()
        for i, case in enumerate(cases):
            o = run_case(case, root / "cases", args.timeout, memory_mb)
            counts[case.group][o.kind] += 1
            worst[case.group] = max(worst[case.group], o.seconds)
            peak[case.group] = max(peak[case.group], o.peak_mb)
            results.append(
                {"case": case.name, "group": case.group, "args": case.args, **o.__dict__}
            )
            if o.kind in BAD_OUTCOMES:
                print(f"{case.name}: {o.kind}: {o.detail[-800:]!r}", file=sys.stderr, flush=True)
            if (i + 1) % 50 == 0:
                print(
                    f"  {i + 1}/{len(cases)} cases, {time.perf_counter() - start:.0f} s",
                    file=sys.stderr,
                    flush=True,
                )
        if cases:
            kinds = ["ok", "error", "usage", *BAD_OUTCOMES]
            print("| reader | cases | " + " | ".join(kinds) + " | slowest s | peak MB |")
            print("| --- " * (len(kinds) + 4) + "|")
            for group, c in counts.items():
                row = " | ".join(str(c.get(k, 0)) for k in kinds)
                n = sum(c.values())
                print(f"| {group} | {n} | {row} | {worst[group]:.1f} | {peak[group]:.0f} |")
        if args.json is not None:
            args.json.write_text(json.dumps(results, indent=1, default=str))
    finally:
        for p in (root / "cases").rglob("*") if (root / "cases").exists() else []:
            if p.is_dir():
                p.chmod(0o700)
        shutil.rmtree(root, ignore_errors=True)


if __name__ == "__main__":
    main()
