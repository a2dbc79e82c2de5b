"""`mcl simulate`, `mcl kidnap` and `mcl evaluate` end to end, through the real pipeline."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from converters.course_log import LaserRecord, iter_records
from pipeline.cli import app
from pipeline.trajectory import read_tum_comments, read_tum_ns, write_tum
from tests.recordings._data import small_course_log

runner = CliRunner()
SIM_ARGS = ["--seed", "11", "--duration", "40", "--dynamic-obstacles", "--noise-sigma-m", "0.12"]


@pytest.fixture(scope="module")
def sim_log(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A 40 s simulated Wean log with people and 12 cm laser noise (truth beside it)."""
    out = tmp_path_factory.mktemp("sim") / "sim.log"
    result = runner.invoke(app, ["simulate", "-o", str(out), *SIM_ARGS, "--no-progress"])
    assert result.exit_code == 0, result.output
    return out


def test_simulate_writes_a_course_log_and_its_truth(sim_log: Path, tmp_path: Path) -> None:
    truth = sim_log.with_name("sim.tum")  # the default: beside the log
    t_ns, pose = read_tum_ns(truth)
    scans = [r for r in iter_records(sim_log) if isinstance(r, LaserRecord)]
    assert len(scans) == t_ns.shape[0] > 200
    np.testing.assert_array_equal([r.t_ns for r in scans], t_ns)  # one pose per scan
    assert scans[0].laser_offset() == pytest.approx((0.25, 0.0, 0.0), abs=1e-6)
    # The truth is in the map frame (inside the 80 m Wean map), the odometry is not.
    assert pose[:, :2].min() > 0 and pose[:, :2].max() < 80
    odom0 = np.array([scans[0].x_m, scans[0].y_m])
    assert np.hypot(*(odom0 - pose[0, :2])) > 1.0
    comments = read_tum_comments(truth)
    assert comments["seed"] == "11" and "people" in comments["dynamic_obstacles"]
    # Same seed, same files.
    again = tmp_path / "again.log.gz"
    result = runner.invoke(
        app, ["simulate", "-o", str(again), "--truth", str(tmp_path / "t.tum"), *SIM_ARGS,
              "--no-progress"],
    )  # fmt: skip
    assert result.exit_code == 0, result.output
    assert "sim" not in result.stdout.split(":")[0] and "scans" in result.stdout
    import gzip

    assert gzip.open(again).read() == sim_log.read_bytes()
    assert (tmp_path / "t.tum").read_text() == truth.read_text()


def test_default_filter_localizes_a_short_simulated_log(sim_log: Path, tmp_path: Path) -> None:
    """Tracking from a prior 0.36 m / 5.7 deg off the truth (global init: the benchmark)."""
    truth = sim_log.with_name("sim.tum")
    _, pose = read_tum_ns(truth)
    x, y, th = pose[0] + np.array([0.3, -0.2, 0.1])
    est = tmp_path / "est.tum"
    result = runner.invoke(
        app, ["run", str(sim_log), "--no-recording", "--no-progress", "--particles", "3000",
              "--initial-pose", f"{x},{y},{th}", "--trajectory", str(est)],
    )  # fmt: skip
    assert result.exit_code == 0, result.output
    result = runner.invoke(app, ["evaluate", str(est), "--truth", str(truth), "--json",
                                 "--require-success"])  # fmt: skip
    assert result.exit_code == 0, result.output
    m = json.loads(result.stdout)
    assert m["success"] and m["converged"] and m["time_to_converge_s"] < 5.0
    assert m["ate_rmse_m"] < 0.15 and m["final_position_error_m"] < 0.3
    assert m["kidnap_at_s"] is None and len(m["series"]["t_s"]) == m["n_poses"]


def test_evaluate_table_and_kidnap_time_from_the_truth_file(tmp_path: Path) -> None:
    t = np.arange(100, dtype=np.int64) * 100_000_000
    truth = np.stack([np.linspace(1, 11, 100), np.full(100, 5.0), np.zeros(100)], axis=1)
    est = truth.copy()
    est[50:70, 0] += 4.0  # lost for 2 s after a kidnapping at 5 s
    write_tum(tmp_path / "truth.tum", t, truth, {"kidnap_at_s": "5.0"})
    write_tum(tmp_path / "est.tum", t, est)
    result = runner.invoke(app, ["evaluate", str(tmp_path / "est.tum"), "--truth",
                                 str(tmp_path / "truth.tum")])  # fmt: skip
    assert result.exit_code == 0, result.output
    out = result.stdout
    assert "kidnapped at                 5.000 s (from the truth file)" in out
    assert (
        "recovery time                2.00 s" in out and "success                      yes" in out
    )
    assert "error over time:" in out
    # An estimate 1 m off everywhere fails; --require-success makes that exit status 3.
    write_tum(tmp_path / "off.tum", t, truth + np.array([1.0, 0.0, 0.0]))
    result = runner.invoke(app, ["evaluate", str(tmp_path / "off.tum"), "--truth",
                                 str(tmp_path / "truth.tum"), "--require-success"])  # fmt: skip
    assert result.exit_code == 3 and "success                      no" in result.stdout


def test_evaluate_on_the_log_agrees_with_the_run(tmp_path: Path) -> None:
    log = small_course_log(tmp_path / "small.log")
    cfg = tmp_path / "fast.toml"
    cfg.write_text(
        '[filter]\nsensor_model = "likelihood_field"\n[kld]\nenabled = false\n'
        "[augmented]\nenabled = false\n[hypotheses]\nenabled = false\n"
    )
    est, summary = tmp_path / "e.tum", tmp_path / "s.json"
    result = runner.invoke(
        app, ["run", str(log), "--config", str(cfg), "--particles", "500", "--no-recording",
              "--no-progress", "--trajectory", str(est), "--summary-json", str(summary)],
    )  # fmt: skip
    assert result.exit_code == 0, result.output
    result = runner.invoke(app, ["evaluate", str(est), "--log", str(log), "--json"])
    assert result.exit_code == 0, result.output
    got, want = json.loads(result.stdout), json.loads(summary.read_text())
    assert got["n_scans"] == want["n_scans"] == got["n_evaluated"]
    assert got["scan_agreement_mean"] == pytest.approx(want["scan_agreement_mean"], abs=1e-3)
    assert got["scan_agreement_median_last80"] == pytest.approx(
        want["scan_agreement_median_last80"], abs=1e-3
    )
    result = runner.invoke(app, ["evaluate", str(est), "--log", str(log), "--kidnap-at", "5"])
    assert result.exit_code == 0 and "relocalization time" in result.stdout


def test_kidnap_command(tmp_path: Path) -> None:
    out = tmp_path / "k.log"
    result = runner.invoke(app, ["kidnap", "robotdata1", "--remove", "60:70", "-o", str(out)])
    assert result.exit_code == 0, result.output
    assert result.stdout.startswith("removed ") and "odometry jumps" in result.stdout
    t = [r.t_ns for r in iter_records(out)]
    assert not any(60 * 10**9 <= s < 70 * 10**9 for s in t) and len(t) > 2000
    result = runner.invoke(app, ["kidnap", "robotdata1", "--remove", "60", "-o", str(out)])
    assert result.exit_code == 1
    assert result.output.strip().splitlines() == [
        "error: --remove: expected T0:T1 in seconds, got '60'"
    ]


@pytest.mark.parametrize(
    "args, message",
    [
        (["evaluate", "e.tum"], "give exactly one of --truth and --log"),
        (["evaluate", "missing.tum", "--truth", "x.tum"], "missing.tum: no such file"),
        (["simulate", "-o", "x.log", "--kidnap-at", "99", "--duration", "10"], "kidnap_at_s"),
        (["simulate", "-o", "x.log", "--map", "nope.dat"], "nope.dat: no such map file"),
    ],
)
def test_bad_input_is_one_line(args: list[str], message: str, tmp_path: Path,
                               monkeypatch: pytest.MonkeyPatch) -> None:  # fmt: skip
    monkeypatch.chdir(tmp_path)
    (tmp_path / "e.tum").write_text("0.0 1 2 0 0 0 0 1\n")
    result = runner.invoke(app, args)
    assert result.exit_code == 1
    lines = result.output.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and message in lines[0]
    assert not (tmp_path / "x.log").exists()


def test_read_tum_ns_is_exact_and_names_bad_lines(tmp_path: Path) -> None:
    t = np.array([0, 1, 999_999_999, 123_456_789_012], dtype=np.int64)
    pose = np.array([[1.0, 2.0, 0.5], [1.5, 2.5, -3.0], [0, 0, math.pi - 1e-9], [3, 4, 0]])
    write_tum(tmp_path / "a.tum", t, pose, {"k": "v"})
    t2, p2 = read_tum_ns(tmp_path / "a.tum")
    np.testing.assert_array_equal(t2, t)
    np.testing.assert_allclose(p2, pose, atol=1e-8)
    (tmp_path / "b.tum").write_text("# c\n1.0 1 2 0 0 0 0 1\n2.0 1 2 0 0 0 x 1\n")
    from converters.errors import InputError

    with pytest.raises(InputError, match=r"b.tum:3: TUM line has a field that is not a number"):
        read_tum_ns(tmp_path / "b.tum")
