"""`mcl calibrate` and `mcl plot-sensor-model`: outputs, the written config, errors.

The calibration input is a 57-scan slice of robotdata1 with a trajectory that is the slice's
odometry moved rigidly onto the pose `mcl run robotdata1` (seed 0) estimated at t = 56.107 s,
after it converged: dead reckoning over 4 m, good enough for the beam model to be learnable,
and with motion residuals that are exactly zero.
"""

from __future__ import annotations

import gzip
import math
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from converters.bundled import bundled_log_path, bundled_map_path
from converters.convert import read_log_via_mcap
from converters.errors import InputError
from mcl.config import FilterConfig
from mcl.geometry import compose_delta
from mcl.types import ScanSequence
from pipeline.calibrate import command, readings, report
from pipeline.cli import app
from pipeline.config import load_config, render_config
from pipeline.trajectory import write_tum

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
SLICE_LINES = (920, 1090)  # robotdata1 lines 921..1090: 57 scans from t = 55.97 s
ANCHOR_T_NS = 56_107_452_000
# `mcl run robotdata1 --trajectory` (seed 0, converged at scan 80) at ANCHOR_T_NS (scan 299).
ANCHOR_POSE = (53.4977778, 38.4803085, 2.0 * math.atan2(-0.99964491, 0.0266468366))


@dataclass(frozen=True)
class Slice:
    log: Path
    trajectory: Path
    scans: ScanSequence
    pose: np.ndarray


def dead_reckoning(odom: np.ndarray, k: int, anchor: np.ndarray) -> np.ndarray:
    """Return poses (S, 3): the odometry composed from ``anchor`` at scan k, both ways."""
    pose = np.empty_like(odom)
    pose[k] = anchor
    for i in range(k + 1, odom.shape[0]):
        pose[i] = compose_delta(pose[i - 1], odom[i - 1], odom[i])
    for i in range(k - 1, -1, -1):
        pose[i] = compose_delta(pose[i + 1], odom[i + 1], odom[i])
    return pose


@pytest.fixture(scope="module")
def data(tmp_path_factory: pytest.TempPathFactory) -> Slice:
    tmp = tmp_path_factory.mktemp("calib")
    with gzip.open(bundled_log_path("robotdata1"), "rt") as f:
        lines = f.readlines()
    log = tmp / "slice.log"
    log.write_text("".join(lines[SLICE_LINES[0] : SLICE_LINES[1]]))
    read = read_log_via_mcap(log, bundled_map_path())
    scans = read.scans
    k = int(np.argmin(np.abs(scans.t_ns - ANCHOR_T_NS)))
    assert scans.t_ns[k] == ANCHOR_T_NS
    pose = dead_reckoning(scans.odom, k, np.array(ANCHOR_POSE))
    traj = write_tum(tmp / "slice.tum", scans.t_ns, pose)
    return Slice(log, traj, scans, pose)


@pytest.fixture(scope="module")
def outcome(data: Slice, tmp_path_factory: pytest.TempPathFactory) -> command.CalibrationOutcome:
    out = tmp_path_factory.mktemp("api")
    return command.calibrate(
        command.CalibrateOptions(
            input=str(data.log), trajectory=data.trajectory, output=out / "sensor.toml"
        )
    )


def test_calibrated_config_loads_and_holds_the_fit(outcome: command.CalibrationOutcome) -> None:
    cfg = load_config(outcome.outputs["config"])
    cal = outcome.calibration
    assert cfg == cal.after
    assert cfg.beam.sigma_hit_m == cal.beam.params.sigma_hit_m
    assert cfg.beam.weights() == pytest.approx(cal.beam.params.weights(), abs=1e-12)
    # Everything but the learned values is the base config's.
    base = FilterConfig()
    assert cfg.kld == base.kld and cfg.n_particles == base.n_particles
    same = (base.beam.tempering, base.beam.n_beams_used)
    assert (cfg.beam.tempering, cfg.beam.n_beams_used) == same
    # The readings: every usable scan, every second beam, none lost to bad poses.
    assert cal.n_scans_used == len(outcome.scans)
    assert len(cal.readings) + cal.readings.n_dropped == len(outcome.scans) * 90
    assert cal.readings.n_dropped == 0


def test_real_scans_are_explained_by_hits(outcome: command.CalibrationOutcome) -> None:
    """At good poses most of Wean's readings are hits within a fraction of a metre."""
    p = outcome.calibration.beam.params
    assert outcome.calibration.beam.converged
    assert p.z_hit > 0.6
    assert 0.05 < p.sigma_hit_m < 1.0
    res = outcome.calibration.readings
    assert np.median(np.abs(res.z_m - res.zstar_m)) < 0.3


def test_dead_reckoning_has_no_motion_noise(outcome: command.CalibrationOutcome) -> None:
    m = outcome.calibration.motion
    assert m is not None and m.n_segments > 40
    assert np.all(m.params.as_array() < 1e-9)


def test_fitted_alphas_are_reported_but_not_written_by_default(
    outcome: command.CalibrationOutcome,
) -> None:
    cal = outcome.calibration
    assert cal.motion is not None and not cal.motion_applied
    assert load_config(outcome.outputs["config"]).motion == FilterConfig().motion
    assert cal.learned.motion == cal.motion.params != FilterConfig().motion
    text = report.summary_text(outcome)
    assert "fitted alphas not written" in text
    rows = {r.name: r for r in report.parameter_rows(cal.before, cal.learned)}
    assert rows["alpha1"].after == cal.motion.params.alpha1  # the report shows the fit


def test_apply_motion_writes_the_fitted_alphas(data: Slice, tmp_path: Path) -> None:
    out = command.calibrate(
        command.CalibrateOptions(
            input=str(data.log), trajectory=data.trajectory, output=tmp_path / "s.toml",
            apply_motion=True,
        )
    )  # fmt: skip
    cal = out.calibration
    assert cal.motion is not None and cal.motion_applied
    cfg = load_config(tmp_path / "s.toml")
    assert cfg == cal.after == cal.learned
    assert cfg.motion == cal.motion.params
    words = " ".join((tmp_path / "s.toml").read_text(encoding="utf-8").replace("#", " ").split())
    assert "[motion] alpha1..alpha4 by maximum likelihood" in words


def test_cli_calibrate_writes_config_plots_and_recording(data: Slice, tmp_path: Path) -> None:
    out = tmp_path / "sensor.toml"
    result = CliRunner().invoke(
        app,
        [
            "calibrate", str(data.log), "--trajectory", str(data.trajectory), "-o", str(out),
            "--plots", str(tmp_path / "plots"), "--recording", str(tmp_path / "cal.rrd"),
            "--z-star", "5", "--no-progress", "--no-motion",
        ],
    )  # fmt: skip
    assert result.exit_code == 0, result.output
    assert "[beam] sigma_hit_m" in result.output and "before" in result.output
    cfg = load_config(out)
    assert cfg.motion == FilterConfig().motion  # --no-motion keeps the base alphas
    assert cfg.beam != FilterConfig().beam
    pngs = sorted(p.name for p in (tmp_path / "plots").iterdir())
    assert pngs == ["parameters.png", "sensor_model_z5m.png"]
    for name in pngs:
        assert (tmp_path / "plots" / name).read_bytes()[:8] == PNG_MAGIC
    rerun = Path(sys.executable).parent / "rerun"
    done = subprocess.run(
        [str(rerun), "rrd", "verify", str(tmp_path / "cal.rrd")],
        capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["cal.rrd", "plots", "sensor.toml"]


def test_a_failing_plot_leaves_every_target_as_it_was(
    data: Slice, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The plots are staged with the config: one failing plot writes none of the outputs."""
    from pipeline.calibrate import plots

    out = tmp_path / "sensor.toml"
    out.write_text("# the user's file\n", encoding="utf-8")

    def fail(*args: object, **kwargs: object) -> Path:
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(plots, "plot_parameters", fail)
    result = CliRunner().invoke(
        app,
        [
            "calibrate", str(data.log), "--trajectory", str(data.trajectory), "-o", str(out),
            "--plots", str(tmp_path / "plots"), "--z-star", "5", "--no-progress", "--no-motion",
        ],
    )  # fmt: skip
    assert result.exit_code == 1, result.output
    assert out.read_text(encoding="utf-8") == "# the user's file\n"
    left = (
        sorted(p.name for p in (tmp_path / "plots").iterdir())
        if (tmp_path / "plots").exists()
        else []
    )
    assert left == []  # no plot, no temporary
    assert sorted(p.name for p in tmp_path.iterdir() if p.name != "plots") == ["sensor.toml"]


def test_cli_calibrate_rejects_a_trajectory_of_other_times(data: Slice, tmp_path: Path) -> None:
    other = write_tum(tmp_path / "other.tum", data.scans.t_ns + 3_000_000, data.pose)  # 3 ms
    result = CliRunner().invoke(
        app,
        ["calibrate", str(data.log), "--trajectory", str(other), "-o", str(tmp_path / "x.toml"),
         "--no-progress"],
    )  # fmt: skip
    assert result.exit_code == 1
    assert "no trajectory pose matches a scan time" in result.output
    assert not (tmp_path / "x.toml").exists()


def test_match_trajectory_by_time(data: Slice, tmp_path: Path) -> None:
    t = data.scans.t_ns
    keep = np.arange(0, t.size, 3)
    path = write_tum(tmp_path / "t.tum", t[keep] + 400_000, data.pose[keep])  # 0.4 ms late
    traj = readings.match_trajectory(path, data.scans)
    expected = np.zeros(t.size, dtype=bool)
    expected[keep] = True
    np.testing.assert_array_equal(traj.usable, expected)
    np.testing.assert_allclose(traj.pose[keep], data.pose[keep], atol=1e-6)
    assert np.all(np.isnan(traj.pose[~expected]))


def plot(tmp_path: Path, *args: str) -> tuple[int, str, Path]:
    png = tmp_path / "model.png"
    result = CliRunner().invoke(app, ["plot-sensor-model", *args, "-o", str(png)])
    return result.exit_code, result.output, png


def test_plot_sensor_model_writes_a_png(tmp_path: Path) -> None:
    import matplotlib.image

    cfg = tmp_path / "sharp.toml"
    cfg.write_text("[beam]\nsigma_hit_m = 0.2\nz_max = 0.01\n")
    code, output, png = plot(tmp_path, "--config", str(cfg), "--z-star", "40")
    assert code == 0, output
    data = png.read_bytes()
    assert data[:8] == PNG_MAGIC
    image = matplotlib.image.imread(png)
    assert image.ndim == 3 and image.shape[0] > 300 and image.shape[1] > 600
    assert float(image[..., :3].std()) > 0.05  # drawn, not blank


def test_plot_sensor_model_bad_input(tmp_path: Path) -> None:
    bad = tmp_path / "bad.toml"
    bad.write_text("[beam]\nsigma_hit = 0.2\n")
    code, output, png = plot(tmp_path, "--config", str(bad))
    assert code == 1 and "unknown key 'sigma_hit'" in output and not png.exists()
    code, output, png = plot(tmp_path, "--z-star", "100")
    assert code == 1 and "--z-star" in output and not png.exists()


def test_written_config_is_documented(outcome: command.CalibrationOutcome) -> None:
    text = outcome.outputs["config"].read_text()
    assert text.startswith("# Filter configuration")
    assert "Calibrated by `mcl calibrate` from slice" in text
    assert text.endswith(render_config(outcome.calibration.after).split("[filter]", 1)[1])


def fake_run(converged: list[bool], localized: bool, agreement: float) -> object:
    """Return what `_trajectory_from_runs` reads of a pipeline.run.RunOutcome."""
    from types import SimpleNamespace

    c = np.array(converged)
    result = SimpleNamespace(converged=c, pose=np.arange(3.0 * c.size).reshape(-1, 3))
    summary = {
        "localized": localized, "converged": bool(c[-1]),
        "scan_agreement_median_last80": agreement,
    }  # fmt: skip
    return SimpleNamespace(result=result, summary=summary, input=SimpleNamespace(source="log"))


def test_runs_until_one_localizes(monkeypatch: pytest.MonkeyPatch) -> None:
    import pipeline.run

    runs = {
        5: fake_run([False, True, True, False], False, 0.5),
        6: fake_run([False, True, False, True, True], True, 0.9),
        7: fake_run([True] * 5, True, 0.95),
    }
    seen: list[int] = []

    def run(options: object, progress: object = None) -> object:
        seen.append(options.seed)  # type: ignore[attr-defined]
        return runs[options.seed]  # type: ignore[attr-defined]

    monkeypatch.setattr(pipeline.run, "run", run)
    opts = command.CalibrateOptions(seed=5, tries=3)
    _, traj, warnings = command._trajectory_from_runs(opts, FilterConfig(), None)
    assert seen == [5, 6] and traj.seed == 6 and warnings == []
    # Every converged scan is used, also after a dip.
    assert traj.usable.tolist() == [False, True, False, True, True]
    assert traj.converged_index == 1 and traj.localized
    # None localizes: the one with the most converged scans, with a warning.
    runs[6] = fake_run([False, True, False, False, False], False, 0.9)
    runs[7] = fake_run([False, False, False, False, False], False, 0.99)
    seen.clear()
    _, traj, warnings = command._trajectory_from_runs(opts, FilterConfig(), None)
    assert seen == [5, 6, 7] and traj.seed == 5 and len(warnings) == 1
    # None converges at all: an error naming the input.
    runs[5] = runs[6] = runs[7]
    with pytest.raises(InputError, match="did not converge with 3 seed"):
        command._trajectory_from_runs(opts, FilterConfig(), None)
