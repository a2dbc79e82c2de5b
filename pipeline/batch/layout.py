"""The names of the files in a batch's results folder (see ``pipeline.batch``)."""

from __future__ import annotations

import re

DONE = "done"
TRAJECTORY = "trajectory.tum"
METRICS = "metrics.json"
ERROR = "error.txt"
RECORDING = "recording.rrd"
SPEC = "spec.json"
BATCH_JSON = "batch.json"
NAME_OK = re.compile(r"[^A-Za-z0-9._-]+")
"""Characters replaced by ``_`` in folder names made from file names."""
