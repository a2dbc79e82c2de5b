"""Planning a batch's jobs and running one."""

from __future__ import annotations

from pathlib import Path

import pytest

from converters.errors import InputError
from mcl.config import FilterConfig
from pipeline.batch import jobs as pb

BAD_LOG = "no-such-log"


def test_plan_names_and_duplicates(tmp_path: Path) -> None:
    cfgs = pb.load_config_specs([])
    assert [c.name for c in cfgs] == ["default"] and cfgs[0].config == FilterConfig()
    jobs = pb.plan_jobs(["robotdata3", BAD_LOG], (4, 5), cfgs)
    assert [str(j.rel_dir) for j in jobs] == [
        "default/robotdata3/seed-4", "default/robotdata3/seed-5",
        f"default/{BAD_LOG}/seed-4", f"default/{BAD_LOG}/seed-5",
    ]  # fmt: skip
    (tmp_path / "x").mkdir()
    a, b = tmp_path / "robotdata3.log", tmp_path / "x" / "robotdata3.log"
    a.write_text("")
    b.write_text("")
    with pytest.raises(InputError, match="two logs named 'robotdata3'"):
        pb.plan_jobs([str(a), str(b)], (0,), cfgs)
    (tmp_path / "x" / "default.toml").write_text("")
    with pytest.raises(InputError, match="two configurations named 'default'"):
        pb.load_config_specs(["default", str(tmp_path / "x" / "default.toml")])
    assert pb.load_config_specs([], particles=7)[0].config.n_particles == 7


def test_run_job_returns_a_failure_instead_of_raising() -> None:
    cfg = pb.load_config_specs([])[0]
    job = pb.Job(cfg.name, cfg.config, BAD_LOG, BAD_LOG, 0)
    out = pb.run_job(job)
    assert not out.ok and out.t_ns is None and out.error is not None
    assert out.error.startswith(f"{BAD_LOG}: no such file or bundled log")
