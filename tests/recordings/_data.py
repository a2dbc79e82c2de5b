"""Small inputs shared by the recording and pipeline tests (a slice of robotdata1, fast config)."""

from __future__ import annotations

import dataclasses
import gzip
from pathlib import Path

from converters.bundled import bundled_log_path
from mcl.config import FilterConfig


def small_course_log(path: Path, n_lines: int = 200) -> Path:
    """Write the first ``n_lines`` lines of robotdata1 (about a third are scans) to ``path``."""
    with gzip.open(bundled_log_path("robotdata1"), "rt") as f:
        lines = [next(f) for _ in range(n_lines)]
    path.write_text("".join(lines))
    return path


def fast_config(n_particles: int = 2000, kld: tuple[int, int] | None = None) -> FilterConfig:
    """Return a config that needs no range table (likelihood field), with few particles.

    KLD-sampling is off unless ``kld`` gives its (min, max) particle counts.
    """
    cfg = FilterConfig(n_particles=n_particles, sensor_model="likelihood_field")
    if hasattr(cfg, "kld"):
        k = cfg.kld
        if kld is None:
            k = dataclasses.replace(k, enabled=False)
        else:
            k = dataclasses.replace(k, enabled=True, min_particles=kld[0], max_particles=kld[1])
        cfg = dataclasses.replace(cfg, kld=k)
    return cfg
