"""CLI commands: batch, report."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from pipeline.cli.common import (
    BaseFrameOption,
    OdomFrameOption,
    OdomTopicOption,
    ProgressOption,
    ScanTopicOption,
    guard,
)
from pipeline.cli.defaults import FieldDefault, field_value

_BATCH = "pipeline.batch.runner:BatchOptions"


class _DefaultSeeds:
    """BatchOptions' default seeds as ``--seeds`` text (``A-B`` or a list), read lazily."""

    def __call__(self) -> str:
        seeds = tuple(field_value(f"{_BATCH}.seeds"))
        if len(seeds) > 1 and seeds == tuple(range(seeds[0], seeds[-1] + 1)):
            return f"{seeds[0]}-{seeds[-1]}"
        return ",".join(str(s) for s in seeds)

    def __str__(self) -> str:
        return self()


__all__ = ["batch", "register", "report"]


def batch(
    *,
    logs: Annotated[
        list[str] | None,
        typer.Argument(
            help="Bundled log names, course logs or ROS bags (default: robotdata1..5). "
            "Paths must be readable on the workers.",
            show_default=False,
        ),
    ] = None,
    seeds: Annotated[
        str,
        typer.Option(
            "--seeds",
            help="Seeds: N, A-B (inclusive) or a comma list.",
            default_factory=_DefaultSeeds(),
        ),
    ],
    config: Annotated[
        list[str] | None,
        typer.Option(
            "--config",
            help='Filter config TOML; repeat to compare several ("default": the shipped '
            "defaults). Each gets results/<file stem>/.",
        ),
    ] = None,
    output: Annotated[
        Path,
        typer.Option(
            "-o",
            "--output",
            help="Results folder.",
            default_factory=FieldDefault(f"{_BATCH}.output"),
        ),
    ],
    truth_dir: Annotated[
        Path | None,
        typer.Option("--truth-dir", help="Folder of <log>.tum ground truth for ATE/success."),
    ] = None,
    record: Annotated[
        bool, typer.Option("--record", help="Also store each run's Rerun recording.")
    ] = False,
    scheduler: Annotated[
        str | None,
        typer.Option(
            "--scheduler",
            metavar="tcp://HOST:8786",
            help="Send the jobs to this Dask scheduler (default: a local cluster).",
        ),
    ] = None,
    workers: Annotated[
        int | None,
        typer.Option("--workers", help="Local cluster worker processes (default: one per core)."),
    ] = None,
    map_path: Annotated[
        Path | None, typer.Option("--map", help="Map for every log (as in `mcl run --map`).")
    ] = None,
    scans: Annotated[
        str | None,
        typer.Option("--scans", metavar="START:STOP", help="Run on a slice of each log."),
    ] = None,
    particles: Annotated[
        int | None, typer.Option("--particles", help="Particle count (overrides configs).")
    ] = None,
    retry_failed: Annotated[
        bool, typer.Option("--retry-failed", help="Run failed runs again (default: skip).")
    ] = False,
    scan_topic: ScanTopicOption = None,
    odom_topic: OdomTopicOption = None,
    odom_frame: OdomFrameOption = None,
    base_frame: BaseFrameOption = None,
    progress: ProgressOption = True,
) -> None:
    """Run every log x seed x config on Dask; store each run; write the summary.

    Runs already finished under the results folder are skipped (resume); a failing run is
    recorded (error.txt) and the batch goes on. Exit status 0 unless the input is bad (1).
    """

    def go() -> None:
        from converters.bag_assembly import BagOptions
        from pipeline.batch.jobs import DEFAULT_LOGS
        from pipeline.batch.runner import BatchOptions, run_batch
        from pipeline.cli.parsing import parse_scan_range, parse_seeds
        from pipeline.progress import batch_progress

        options = BatchOptions(
            logs=tuple(logs) if logs else DEFAULT_LOGS,
            seeds=parse_seeds(seeds),
            configs=tuple(config or ()),
            output=output,
            truth_dir=truth_dir,
            record=record,
            scheduler=scheduler,
            workers=workers,
            map_path=map_path,
            topics=BagOptions(scan_topic, odom_topic, odom_frame, base_frame),
            scans=parse_scan_range(scans) if scans is not None else None,
            particles=particles,
            retry_failed=retry_failed,
        )
        with batch_progress(progress) as bar:
            result = run_batch(options, bar)
        typer.echo(result.line())
        for rec in result.records:
            if not rec.ok:
                typer.echo(f"failed: {rec.config}/{rec.log}/seed-{rec.seed}: {rec.error}")
        summary = [p for p in result.summary_paths if p.suffix == ".md"]
        if summary:
            typer.echo(summary[0].read_text(encoding="utf-8"), nl=False)

    guard(go)


def report(
    results: Annotated[Path, typer.Argument(help="Results folder written by `mcl batch`.")] = Path(
        "results"
    ),
    truth_dir: Annotated[
        Path | None,
        typer.Option(
            "--truth-dir",
            help="Folder of <log>.tum ground truth (default: the last batch's, if any).",
        ),
    ] = None,
    plots: Annotated[bool, typer.Option("--plots/--no-plots", help="Write the PNG plots.")] = True,
    recording: Annotated[
        bool,
        typer.Option("--recording/--no-recording", help="Write the comparison .rrd."),
    ] = True,
) -> None:
    """Summarize a results folder: CSV + Markdown table, PNG plots, comparison .rrd."""

    def go() -> None:
        from pipeline.report.write import write_report

        paths = write_report(results, truth_dir, plots=plots, recording=recording)
        typer.echo(paths.markdown.read_text(encoding="utf-8"), nl=False)
        typer.echo("wrote " + ", ".join(str(p) for p in paths.paths()))

    guard(go)


def register(app: typer.Typer) -> None:
    """Add this module's commands to ``app``."""
    app.command()(batch)
    app.command()(report)
