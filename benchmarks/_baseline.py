"""Interleaved old/new timing: load a module as it was at a git revision, time both in turns.

The machine is shared, so a benchmark's numbers drift with other load; timing the baseline
and the current kernel alternately in one process, on the same inputs, keeps the ratio
meaningful. ``module_at(rev, "mcl/sensors/beam.py")`` returns that file at ``rev`` as a separate
module (its own imports resolve to the current package; its Numba kernels are cached next to
the copy, keyed by the commit, so only the first run compiles them).
"""

from __future__ import annotations

import hashlib
import importlib.util
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType

REPO = Path(__file__).resolve().parents[1]


def module_at(rev: str, *relpaths: str) -> ModuleType:
    """Return the first of ``relpaths`` that exists at git revision ``rev``, imported anew.

    Give the module's current path first and the paths it had in older revisions after it
    (e.g. "mcl/raycast/table.py", "mcl/raycast.py").
    """

    def git(*args: str) -> str:
        return subprocess.run(
            ["git", *args], cwd=REPO, capture_output=True, text=True, check=True
        ).stdout

    commit = git("rev-parse", "--verify", f"{rev}^{{commit}}").strip()
    listed = set(git("ls-tree", "-r", "--name-only", commit).splitlines())
    found = [r for r in relpaths if r in listed]
    if not found:
        raise SystemExit(f"none of {', '.join(relpaths)} exists at {rev}")
    relpath = found[0]
    src = git("show", f"{commit}:{relpath}")
    key = hashlib.sha256(f"{commit}:{relpath}".encode()).hexdigest()[:16]
    folder = Path(tempfile.gettempdir()) / f"mcl-baseline-{key}"
    folder.mkdir(exist_ok=True)
    name = f"baseline_{Path(relpath).stem}_{key}"
    path = folder / f"{name}.py"
    if not path.exists() or path.read_text() != src:
        path.write_text(src)
    spec = importlib.util.spec_from_file_location(name, path)
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    sys.modules[name] = mod
    spec.loader.exec_module(mod)
    return mod


@dataclass(frozen=True)
class Timing:
    """Best and median wall seconds and best CPU seconds (all threads) of repeated calls."""

    best_s: float
    median_s: float
    best_cpu_s: float


def interleaved(fns: Sequence[Callable[[], object]], repeats: int) -> list[Timing]:
    """Return each function's Timing, calling them in turn ``repeats`` times (after a warm-up)."""
    for f in fns:
        f()
    wall: list[list[float]] = [[] for _ in fns]
    cpu: list[list[float]] = [[] for _ in fns]
    for _ in range(max(repeats, 1)):
        for k, f in enumerate(fns):
            c0 = time.process_time()
            t0 = time.perf_counter()
            f()
            wall[k].append(time.perf_counter() - t0)
            cpu[k].append(time.process_time() - c0)
    out = []
    for w, c in zip(wall, cpu, strict=True):
        s = sorted(w)
        out.append(Timing(s[0], s[len(s) // 2], min(c)))
    return out
