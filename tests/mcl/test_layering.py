"""Layering: the filter package imports no I/O, recording or application layer.

``mcl`` must not pull in Rerun, MCAP, the converters or the pipeline (they depend on ``mcl``,
not the other way round). Checked in a fresh interpreter so that nothing the test session
imported already can hide a violation.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
FORBIDDEN = (
    "rerun", "mcap", "mcap_ros2", "converters", "pipeline", "recordings", "matplotlib", "dask",
    "distributed",
)  # fmt: skip

# Every module of the package, found by walking it (a new module is checked without edits).
SCRIPT = """
import importlib, json, pkgutil, sys
import mcl
for info in pkgutil.walk_packages(mcl.__path__, "mcl."):
    importlib.import_module(info.name)
print(json.dumps(sorted(sys.modules)))
"""


def test_mcl_imports_no_io_or_app_layers() -> None:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(REPO), env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    out = subprocess.run(
        [sys.executable, "-c", SCRIPT], cwd=REPO, env=env, capture_output=True, text=True,
        timeout=120, check=True,
    ).stdout  # fmt: skip
    modules = json.loads(out.strip().splitlines()[-1])
    assert {"mcl.localize", "mcl.filter", "mcl.run", "mcl.resampling.hypotheses"} <= set(modules)
    bad = sorted(m for m in modules if m.split(".")[0] in FORBIDDEN)
    assert not bad, f"mcl imports {bad}"


def test_import_mcl_pulls_in_no_recording_or_container_library() -> None:
    """The public API (``import mcl``) imports neither Rerun nor MCAP."""
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(REPO), env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    script = "import json, sys, mcl; print(json.dumps(sorted(sys.modules)))"
    out = subprocess.run(
        [sys.executable, "-c", script], cwd=REPO, env=env, capture_output=True, text=True,
        timeout=120, check=True,
    ).stdout  # fmt: skip
    modules = json.loads(out.strip().splitlines()[-1])
    assert not [m for m in modules if m.split(".")[0] in ("rerun", "mcap", "mcap_ros2")]


def test_the_parts_do_not_import_the_filter() -> None:
    """Imports point one way: motion, sensors, raycast, resampling, estimation, diagnostics and
    recovery never import mcl.filter (checked on their source, so a lazy import counts too)."""
    parts = ("motion", "sensors", "raycast", "resampling", "estimation", "diagnostics", "recovery")
    bad = []
    for part in parts:
        for path in sorted((REPO / "mcl" / part).rglob("*.py")):
            text = path.read_text(encoding="utf-8")
            if "from mcl.filter import" in text or "import mcl.filter" in text:
                bad.append(str(path.relative_to(REPO)))
    assert not bad, bad
